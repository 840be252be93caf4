"""The host keeps its word: reads sent again over a lossy link, writes verified by read-back, a
vanished port reopened, a goal sequence that completes or names the axis that failed and why.

Lockstep boards with seeded faults (deterministic, board time) wherever the fault is the
board's; the realtime pty only for the unplug, which is the pty server's."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from host_fakes import ScriptedTransport

import host
from host import control_table as ct
from host import errors
from host.cli.options import DEFAULT_BAUD
from host.dynamixel import protocol as p
from host.dynamixel.client import DynamixelClient
from host.dynamixel.device import DynamixelDevice
from host.tuning.lockstep import LockstepTransport
from sim_device.board import Board
from sim_device.faults import ENDS, STARTS, parse_fault
from sim_device.realtime import PtyServer

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def lockstep_client(board: Board, retries: int) -> DynamixelClient:
    transport = LockstepTransport(board, baudrate=DEFAULT_BAUD)
    return DynamixelClient(transport, reply_timeout_s=0.01, retries=retries)


# -- reads sent again ----------------------------------------------------------------------------


def test_a_read_over_a_lossy_link_succeeds_with_retries_and_fails_without():
    # 1 % of the bytes lost each way: a READ and its answer (29 bytes) get through 3 times in 4
    def reads(retries: int) -> tuple[int, DynamixelClient]:
        with Board(axes=1, paced_uart=True, faults=["loss=0.01"], fault_seed=7) as board:
            client = lockstep_client(board, retries)
            done = 0
            try:
                for _ in range(30):
                    assert client.read_item(1, ct.MODEL_NUMBER) == ct.CT_MODEL_NUMBER
                    done += 1
            except (errors.NoResponse, errors.CorruptResponse):
                pass
            return done, client

    done, client = reads(retries=0)
    assert done < 30  # a lost byte is a lost read
    done, client = reads(retries=5)
    assert done == 30 and client.resent > 0  # every read, some of them sent again


def test_a_sync_read_asks_again_only_the_ids_whose_answers_were_lost():
    block = (5).to_bytes(4, "little")
    transport = ScriptedTransport([p.build_status(1, 0, block),  # ID 2's answer lost
                                   p.build_status(2, 0, (7).to_bytes(4, "little"))])
    client = DynamixelClient(transport, reply_timeout_s=0.01)
    assert client.sync_read_item([1, 2], "present_position") == {1: 5, 2: 7}
    assert transport.written[1] == p.build_packet(
        p.BROADCAST_ID, p.SYNC_READ, bytes([132, 0, 4, 0, 2]))  # ID 2 only


def test_a_retry_keeps_the_answers_behind_one_lost_again():
    def answer(i):
        return p.build_status(i, 0, (10 * i).to_bytes(4, "little"))

    transport = ScriptedTransport([answer(1),  # 2's and 3's lost
                                   answer(3),  # the retry of 2 and 3: 2's lost again, 3's kept
                                   answer(2)])
    client = DynamixelClient(transport, reply_timeout_s=0.01)
    assert client.sync_read_item([1, 2, 3], "present_position") == {1: 10, 2: 20, 3: 30}
    asked = [w[12:-2] for w in transport.written]  # the IDs each SYNC_READ asks
    assert asked == [bytes([1, 2, 3]), bytes([2, 3]), bytes([2])]


def test_a_write_is_sent_again_but_reboot_and_action_are_not():
    transport = ScriptedTransport([b"", p.build_status(1)])  # the first answer lost
    client = DynamixelClient(transport, reply_timeout_s=0.01)
    client.write_item(1, "goal_position", 100)
    assert len(transport.written) == 2 and transport.written[0] == transport.written[1]
    for op, name in ((lambda c: c.reboot(1), "REBOOT"), (lambda c: c.action(1), "ACTION"),
                     (lambda c: c.reg_write(1, 116, b"\0\0\0\0"), "REG_WRITE"),
                     (lambda c: c.factory_reset(1), "FACTORY_RESET")):
        transport = ScriptedTransport([b"", p.build_status(1)])
        with pytest.raises(errors.NoResponse, match=f"ID 1 to {name} within 10 ms$"):
            op(DynamixelClient(transport, reply_timeout_s=0.01))
        assert len(transport.written) == 1  # executed once at most


def test_crc_error_status_is_resent_whatever_the_instruction():
    # the device did not execute a packet it saw corrupted: sending it again is safe
    transport = ScriptedTransport([p.build_status(1, errors.CRCError.code), p.build_status(1)])
    DynamixelClient(transport).reboot(1)
    assert len(transport.written) == 2


def test_after_the_retries_the_error_says_how_often_it_was_sent():
    client = DynamixelClient(ScriptedTransport(), reply_timeout_s=0.01, retries=2)
    with pytest.raises(errors.NoResponse, match="ID 4 to PING within 10 ms, 3 tries$"):
        client.ping(4)
    with pytest.raises(ValueError, match="retries must be an integer >= 0"):
        DynamixelClient(ScriptedTransport(), retries=-1)


# -- writes verified -----------------------------------------------------------------------------


def test_a_verified_write_the_device_does_not_take_raises_naming_the_item_and_both_values():
    # an encoder error in Shutdown: Torque Enable is answered, but stays 0 until REBOOT
    with Board(axes=1, paced_uart=True, faults=["noise:1=20000@0.01+0.05"]) as board:
        client = lockstep_client(board, retries=0)
        client.write_item(1, "profile_velocity", 300, verify=True)  # it holds: no error
        client.transport.sleep(0.1)
        assert client.read_item(1, "hardware_error_status") & 0x08
        with pytest.raises(errors.VerifyError) as info:
            client.write_item(1, "torque_enable", 1, verify=True)
        assert str(info.value) == "ID 1: torque_enable (64) reads 0 after writing 1"
        assert (info.value.id, info.value.written, info.value.read) == (1, 1, 0)
        with pytest.raises(errors.VerifyError, match=r"^ID 1: torque_enable \(64\) reads 0"):
            client.write(1, ct.TORQUE_ENABLE.address, b"\x01", verify=True)


# -- a goal sequence completes or names the axis ---------------------------------------------------


def test_a_goal_whose_sync_write_was_lost_is_sent_again_and_reached():
    with Board(axes=2, paced_uart=True) as board:
        dev = DynamixelDevice(lockstep_client(board, retries=3), ids=[1, 2])
        dev.enable()
        board.add_fault(f"loss=1@{board.time_s}+0.001")  # the SYNC_WRITE (and a poll) lost
        dev.sync_goals({1: 3000, 2: -3000})
        states = dev.wait_reached(tol=20, timeout=3)
        assert all(abs(states[i].position - g) <= 20 for i, g in ((1, 3000), (2, -3000)))
        assert dev.read_goals([1, 2]) == {1: 3000, 2: -3000}


def test_a_goal_sequence_with_an_encoder_error_axis_fails_naming_that_axis():
    # noise pulses on both channels: undecodable transitions, the axis stops with 0x08 + 0x40
    with Board(axes=3, paced_uart=True, faults=["noise:2=20000@0.05"], fault_seed=1) as board:
        dev = DynamixelDevice(lockstep_client(board, retries=3), ids=[1, 2, 3])
        dev.enable()
        dev.sync_goals({1: 20_000, 2: 20_000, 3: 20_000})
        with pytest.raises(errors.AxisFailed) as info:
            dev.wait_reached(tol=20, timeout=5)
        assert info.value.id == 2
        assert str(info.value).startswith("axis 2: Hardware Error 0x48 (encoder, control_lost), "
                                          "torque off")
        assert board.time_s < 1.0  # at once, not after the timeout


def test_an_axis_that_no_longer_answers_fails_the_wait_naming_it():
    with Board(axes=2, paced_uart=True) as board:
        dev = DynamixelDevice(lockstep_client(board, retries=2), ids=[1, 2])
        dev.enable()
        dev.sync_goals({1: 2000, 2: 2000})
        board.add_fault(f"loss=1@{board.time_s}")  # the wire cut for good
        with pytest.raises(errors.AxisFailed, match="^axis 1: no status to SYNC_READ after 3 "
                                                    "tries$"):
            dev.wait_reached(tol=20, timeout=5)


# -- the port vanishes and comes back ------------------------------------------------------------


def test_a_lockstep_unplug_is_survived_and_logged_with_its_board_time():
    with Board(axes=1, paced_uart=True, faults=["unplug@0.05+0.2"]) as board:
        client = lockstep_client(board, retries=3)
        client.write_item(1, "profile_velocity", 321)
        while board.time_s < 0.5:  # reads across the unplug, each answered
            assert client.read_item(1, "profile_velocity") == 321
            client.transport.sleep(0.01)
        assert client.reopened == 1
        events = board.fault_events()
        assert [(e.t_s, e.what) for e in events] == [(0.05, STARTS), (0.25, ENDS)]
        assert str(events[0]) == "t=0.050000 s unplug: starts, link down"


def test_a_lockstep_link_not_back_within_the_budget_fails_naming_it():
    with Board(axes=1, paced_uart=True, faults=["unplug@0.05+10"]) as board:
        transport = LockstepTransport(board, baudrate=DEFAULT_BAUD)
        client = DynamixelClient(transport, reply_timeout_s=0.01, reopen_timeout_s=0.5)
        transport.sleep(0.1)
        with pytest.raises(errors.PortError, match=r"unplugged; not back within 0.5 s \(6 "
                                                   r"attempts to open it again: port lockstep"):
            client.ping(1)
        assert 0.6 <= board.time_s < 0.7  # the budget in board time


class Linked:
    """A PtyServer behind a symlink that the unplug removes and makes again, as emulate --link."""

    def __init__(self, board: Board, tmp_path, *specs: str):
        self.link = str(tmp_path / "port")
        self.server = PtyServer(board, unplugs=[parse_fault(s) for s in specs],
                                on_port=self._on_port)

    def _on_port(self, port):
        if port is None:
            os.unlink(self.link)
        else:
            os.symlink(port, self.link)

    def __enter__(self) -> Linked:
        os.symlink(self.server.start(), self.link)
        return self

    def __exit__(self, *exc) -> None:
        self.server.stop()


def test_a_replug_during_a_wait_is_survived_and_the_move_completes(tmp_path):
    with Board(axes=1) as board, Linked(board, tmp_path, "unplug@0.3+0.3") as linked:
        with host.connect(linked.link, robot=None, timeout_s=0.1) as dev:
            dev.client.write_item(1, "profile_velocity", 0)
            dev.enable()
            while board.time_s < 0.1:
                time.sleep(0.01)
            dev.sync_goals({1: 18_000})  # 0.6 s at Velocity Limit: the unplug is on the way
            state = dev.wait_reached(tol=20, timeout=10, poll_s=0.005)[1]
            assert abs(state.position - 18_000) <= 20
            assert dev.client.reopened == 1
            assert dev.client.read_item(1, "torque_enable") == 1  # the board ran on
        events = linked.server.events
        assert [e.what for e in events] == [STARTS, ENDS]
        assert 0.3 <= events[0].t_s < events[1].t_s and events[1].t_s >= 0.6
        assert "closed" in str(events[0]) and "back as /dev/pts/" in str(events[1])


# -- the command line ----------------------------------------------------------------------------


def _hilbridge(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def test_goals_wait_on_an_encoder_error_axis_prints_one_line_and_exits_1(emulator_factory):
    emu = emulator_factory("--axes", "2", "--fault", "noise:2=20000@0.5")
    out = _hilbridge("goals", "--port", emu.port, "1=20000", "2=20000", "--wait")
    assert out.returncode == 1, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines[-1].startswith("hilbridge goals: error: axis 2: Hardware Error 0x48 (encoder, "
                                "control_lost), torque off")
    assert "Traceback" not in out.stderr


def test_emulate_unplug_closes_and_remakes_the_link_and_logs_it(emulator_factory, tmp_path):
    link = str(tmp_path / "dxl")
    emu = emulator_factory("--axes", "1", "--link", link, "--fault", "unplug@1+0.5")
    deadline = time.monotonic() + 20
    while os.path.islink(link):  # until the unplug (the pty's path may come back the same)
        assert time.monotonic() < deadline
        time.sleep(0.01)
    while not os.path.islink(link):  # until the replug
        assert time.monotonic() < deadline
        time.sleep(0.01)
    out = _hilbridge("ping", "--port", link)
    assert out.returncode == 0, out.stderr
    assert emu.stop() == 0
    log = emu.proc.stderr.read().decode()
    assert "unplug: starts" in log and "unplug: ends, the pty back as" in log


def test_the_demo_tour_over_a_lossy_link_completes_with_retries_and_names_the_axis_without():
    # the short version of benchmarks/bench_retries.py: 0.1 % of the bytes lost, seeded
    from host.arm.motion import through_points
    from host.cli import demo
    from host.cli.emulators import lockstep_robot
    from host.robot import load_robot

    robot = load_robot(demo.DEMO_ROBOT)

    def tour(retries: int):
        with lockstep_robot(robot, ["loss=0.001"], fault_seed=0, retries=retries) as dev:
            result = through_points(dev, robot.description.arm, demo.POINTS_M,
                                    segment_s=demo.SEGMENT_S, rate_hz=demo.STREAM_HZ,
                                    tol_counts=demo.TOL_COUNTS, timeout_s=demo.STEP_TIMEOUT_S)
            return result, dev.client.resent

    with pytest.raises(errors.AxisFailed, match=r"^axis [123]: no status to SYNC_READ"):
        tour(retries=0)
    result, resent = tour(retries=3)
    assert resent > 0 and len(result.points) == len(demo.POINTS_M)
    assert max(p.error_m for p in result.points) < 0.005  # every point reached, within 5 mm


def test_a_command_whose_port_does_not_come_back_prints_one_line_and_exits_1(tmp_path, capsys):
    from host.cli import main

    with Board(axes=1) as board, Linked(board, tmp_path, "unplug@1+30") as linked:
        status = main(["state", "--port", linked.link, "--watch", "50", "--reopen-timeout", "0.3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1
    assert len(err) == 1 and err[0].startswith("hilbridge state: error: ")
    assert "not back within 0.3 s" in err[0] and "Traceback" not in err[0]


def test_a_reboot_resent_after_a_crc_error_is_not_sent_a_third_time():
    # the second REBOOT may have run with its status lost: the error is that, not the CRC
    transport = ScriptedTransport([p.build_status(1, errors.CRCError.code)])
    with pytest.raises(errors.NoResponse, match="ID 1 to REBOOT within 10 ms, 2 tries$"):
        DynamixelClient(transport, reply_timeout_s=0.01).reboot(1)
    assert len(transport.written) == 2
