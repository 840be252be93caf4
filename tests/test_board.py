"""The virtual board in lockstep: the firmware closing its loops on the plant, driven with real
Dynamixel 2.0 bytes (host.dynamixel.protocol builds and parses them), and the board's own promises:
every encoder edge reaches the firmware in order, glitches are injectable, several boards run side
by side (each thread's HAL calls reach its own board), and the clock is exact and deterministic.
"""

from __future__ import annotations

import math
import struct
import threading

import pytest

from host.dynamixel.protocol import (
    BROADCAST_ID,
    PING,
    READ,
    SYNC_WRITE,
    WRITE,
    StatusParser,
    build_packet,
)
from sim_device.board import Board

# control-table addresses (firmware/core/control_table.def)
OPERATING_MODE, TORQUE_ENABLE, HARDWARE_ERROR_STATUS = 11, 64, 70
BUS_WATCHDOG, GOAL_PWM, GOAL_VELOCITY = 98, 100, 104
VELOCITY_LIMIT = 44
PROFILE_ACCELERATION, PROFILE_VELOCITY, GOAL_POSITION = 108, 112, 116
MOVING, PRESENT_POSITION = 122, 132
ERR_DATA_RANGE, ERR_ALERT = 4, 0x80
MODE_PWM = 16

POSITION_TOLERANCE_COUNTS = 2  # a position goal is reached to within this (x4 counts; 0.35 deg)


def status(board: Board, dxl_id: int, instruction: int, params: bytes = b""):
    parser = StatusParser()
    parser.feed(board.transact(build_packet(dxl_id, instruction, params)))
    st = parser.next()
    assert st is not None and st.id == dxl_id
    return st


def write(board: Board, dxl_id: int, address: int, data: bytes):
    return status(board, dxl_id, WRITE, struct.pack("<H", address) + data)


def read_u32(board: Board, dxl_id: int, address: int, size: int, signed: bool = False) -> int:
    st = status(board, dxl_id, READ, struct.pack("<HH", address, size))
    assert st.code == 0
    return int.from_bytes(st.params, "little", signed=signed)


def sync_write(board: Board, address: int, size: int, values: list[int]) -> None:
    body = b"".join(bytes([k + 1]) + v.to_bytes(size, "little", signed=True)
                    for k, v in enumerate(values))
    board.write(build_packet(BROADCAST_ID, SYNC_WRITE, struct.pack("<HH", address, size) + body))
    assert board.read() == b""  # no status for a broadcast


def test_ping_every_axis(board):
    for dxl_id in (1, 2, 3):
        st = status(board, dxl_id, PING)
        assert st.code == 0 and st.params == bytes([0x42, 0x48, 1])  # model 18498 "HB", fw 1


def test_position_goals_reached_on_three_axes(board):
    goals = [4096, -3000, 777]
    sync_write(board, PROFILE_ACCELERATION, 4, [200_000] * 3)
    sync_write(board, PROFILE_VELOCITY, 4, [20_000] * 3)
    for dxl_id in (1, 2, 3):
        assert write(board, dxl_id, TORQUE_ENABLE, b"\x01").code == 0
    sync_write(board, GOAL_POSITION, 4, goals)
    board.step(3.0)
    for k, goal in enumerate(goals):
        s = board.axis_state(k)
        assert abs(s.count - goal) <= POSITION_TOLERANCE_COUNTS
        assert read_u32(board, k + 1, PRESENT_POSITION, 4, signed=True) == s.present_position
        assert abs(s.present_position - s.count) <= 1
        assert read_u32(board, k + 1, MOVING, 1) == 0
        assert abs(s.omega_rad_s) < 1.0 and s.hardware_error_status == 0


def test_bus_watchdog_stops_the_motor_and_refuses_goals(board):
    # Velocity Limit up to the 40 000 counts/s goal (above the default)
    assert write(board, 1, VELOCITY_LIMIT, struct.pack("<I", 40_000)).code == 0
    assert write(board, 1, OPERATING_MODE, bytes([1])).code == 0  # velocity mode
    assert write(board, 1, BUS_WATCHDOG, bytes([5])).code == 0  # 5 x 20 ms
    assert write(board, 1, TORQUE_ENABLE, b"\x01").code == 0
    assert write(board, 1, GOAL_VELOCITY, struct.pack("<i", 40_000)).code == 0
    for _ in range(5):  # the host keeps talking: the watchdog stays quiet
        board.step(0.08)
        assert read_u32(board, 1, BUS_WATCHDOG, 1) == 5
    assert board.axis_state(0).omega_rad_s > 100.0
    board.step(0.5)  # silence past 100 ms
    s = board.axis_state(0)
    assert abs(s.omega_rad_s) < 1.0
    assert read_u32(board, 1, BUS_WATCHDOG, 1, signed=True) == -1
    refused = write(board, 1, GOAL_VELOCITY, struct.pack("<i", 40_000))
    assert refused.code == ERR_DATA_RANGE
    board.step(0.2)
    assert abs(board.axis_state(0).omega_rad_s) < 1.0
    assert write(board, 1, BUS_WATCHDOG, bytes([0])).code == 0  # cleared: goals accepted again
    assert write(board, 1, GOAL_VELOCITY, struct.pack("<i", 40_000)).code == 0
    board.step(0.2)
    assert board.axis_state(0).omega_rad_s > 100.0


def _full_pwm(board: Board, axis: int, duty: int = 885) -> None:
    assert write(board, axis + 1, OPERATING_MODE, bytes([MODE_PWM])).code == 0
    assert write(board, axis + 1, TORQUE_ENABLE, b"\x01").code == 0
    assert write(board, axis + 1, GOAL_PWM, struct.pack("<h", duty)).code == 0


@pytest.mark.parametrize("duty", [885, -885])
def test_every_edge_reaches_the_firmware_at_full_speed(board, duty):
    """At ~900 rad/s the shaft crosses ~15 edges per 50 us step; the firmware's count at each tick
    must equal floor(theta * counts_per_rev / 2 pi) of the shaft at that tick, within 1 count."""
    cpr = board.drives[0].encoder.counts_per_rev
    _full_pwm(board, 0, duty)
    tick = board.tick_s
    top = 0.0
    for _ in range(300):
        theta = board.axis_state(0).theta_rad
        board.step(tick)  # the control tick at the start of this interval samples the count
        s = board.axis_state(0)
        assert abs(s.present_position - math.floor(theta * cpr / (2 * math.pi))) <= 1
        top = max(top, abs(s.omega_rad_s))
    assert top * cpr / (2 * math.pi) * board.step_s > 12  # edges per physics step
    assert s.edges >= abs(s.count) and s.hardware_error_status == 0 and s.glitches == 0
    assert math.copysign(1, s.count) == math.copysign(1, duty)


def test_injected_glitch_sets_the_encoder_error_bit(board):
    _full_pwm(board, 1, 300)
    board.step(0.05)
    assert board.axis_state(1).hardware_error_status == 0
    board.inject_encoder_glitch(1)
    board.step(0.01)
    s = board.axis_state(1)
    assert s.glitches == 1 and s.encoder_error
    assert read_u32(board, 2, HARDWARE_ERROR_STATUS, 1) & 0x08
    assert status(board, 2, PING).error & ERR_ALERT  # the status packets raise the alert bit
    assert board.axis_state(0).hardware_error_status == 0  # other axes unaffected


def _scripted_run(board: Board, out: dict, key: str) -> None:
    for dxl_id in (1, 2, 3):
        write(board, dxl_id, TORQUE_ENABLE, b"\x01")
    sync_write(board, GOAL_POSITION, 4, [3000, -2000, 1000])
    board.step(0.7)
    out[key] = [board.axis_state(k) for k in range(3)]


def test_boards_side_by_side_in_threads_are_independent_and_deterministic():
    """Each thread's HAL calls reach the board that thread is stepping (thread-local pointer):
    two boards stepped at once in two threads end exactly where one board stepped alone ends."""
    results: dict = {}
    with Board(axes=3) as alone:
        _scripted_run(alone, results, "alone")
    boards = [Board(axes=3), Board(axes=3)]
    threads = [threading.Thread(target=_scripted_run, args=(b, results, f"t{k}"))
               for k, b in enumerate(boards)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for b in boards:
        b.close()
    assert results["t0"] == results["alone"] == results["t1"]
    assert results["alone"][0].count > 2000


def test_clock_is_exact_and_tick_divides_into_steps():
    with Board(axes=1, control_hz=1000.0, physics_dt_s=30e-6) as b:
        # the largest step <= 30 us that divides 1 ms
        assert b.step_s == pytest.approx(1e-3 / 34, rel=1e-12)
        for _ in range(1000):
            b.step(b.tick_s)
        assert b.steps == 34_000
        assert b.time_s == pytest.approx(1.0, rel=1e-12)


def test_paced_uart_takes_the_wire_time():
    """Paced: a PING (10 bytes) and its status (14 bytes) at 1 Mbit/s take 240 us on the wire."""
    with Board(axes=1, paced_uart=True) as b:
        t0 = b.time_s
        st = b.transact(build_packet(1, PING))
        elapsed = b.time_s - t0
        assert st[4] == 1 and len(st) == 14
        assert 240e-6 <= elapsed <= 240e-6 + 2 * b.step_s
    with Board(axes=1) as b:  # unpaced: the answer is there at once
        b.write(build_packet(1, PING))
        assert len(b.read()) == 14 and b.time_s == 0.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"axes": 0}, "axes must be 1..6"),
    ({"axes": 7}, "axes must be 1..6"),
    ({"motor": "no-such-motor"}, "unknown motor preset"),
    ({"motor": ["seed004", "faulhaber-1331t012sr", "seed004"]}, "one supply voltage"),
    ({"motor": ["seed004"]}, "3 axes but 1 motors"),
    ({"physics_dt_s": 0.0}, "physics_dt"),
    ({"control_hz": -5.0}, "control_hz"),
])
def test_bad_board_configuration_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Board(**kwargs)


def test_two_boards_serve_their_own_ptys_in_one_process():
    """Realtime serving threads of two boards in one process: each pty is answered by its own
    board's firmware (a 1-axis board has no ID 2; a 2-axis board has)."""
    import serial

    from sim_device.realtime import PtyServer

    with Board(axes=1) as one, Board(axes=2) as two:
        with PtyServer(one) as s1, PtyServer(two) as s2:
            assert s1.port != s2.port
            for port, ids_answering in ((s1.port, {1}), (s2.port, {1, 2})):
                with serial.Serial(port, 1_000_000, timeout=0.3) as ser:
                    ser.write(build_packet(BROADCAST_ID, PING))
                    parser = StatusParser()
                    parser.feed(ser.read(64))
                    assert {st.id for st in parser.packets()} == ids_answering
        assert one.time_s > 0.3 and two.time_s > 0.3  # both clocks followed the wall clock
