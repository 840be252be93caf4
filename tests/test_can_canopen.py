"""The firmware's CANopen CiA 402 face driven by the unmodified `canopen` package, in process:
the realtime board joins python-can's `virtual` channel (sim_device.can_bus.CanBus.join_virtual),
and canopen.Network connects to the same channel. The shipped EDS is the object dictionary.
Then python-can's logger records such a session and can.LogReader reads the traffic back."""

from __future__ import annotations

import itertools
import time

import can
import canopen
import pytest

from host.canopen.eds import EDS_PATH
from sim_device.board import Board
from sim_device.can_bus import CanBus
from sim_device.realtime import PtyServer

_channels = itertools.count()


class VirtualDrive:
    """A realtime 3-axis board on a fresh virtual channel; `listen` joined before it started."""

    def __init__(self):
        self.channel = f"hilbridge-test-{next(_channels)}"
        self.board = Board(axes=3)
        self.bus = CanBus()
        self.bus.join_virtual(self.channel)
        self.listen = can.Bus(interface="virtual", channel=self.channel)
        self.bus.start()
        self.server = PtyServer(self.board, can=self.bus)
        self.server.start()

    def close(self):
        self.server.stop()
        self.bus.stop()
        self.listen.shutdown()
        self.board.close()


@pytest.fixture
def drive():
    d = VirtualDrive()
    yield d
    d.close()


@pytest.fixture
def network(drive):
    net = canopen.Network()
    net.connect(interface="virtual", channel=drive.channel)
    yield net
    net.disconnect()


def _node(network, node_id=1) -> canopen.BaseNode402:
    node = canopen.BaseNode402(node_id, str(EDS_PATH))
    # canopen waits 0.3 s for an SDO answer (one retry); on a machine this loaded the hub's
    # thread can miss that while the drive answers in a tick
    node.sdo.RESPONSE_TIMEOUT = 2.0
    network.add_node(node)
    return node


def _operational(node: canopen.BaseNode402) -> None:
    """NMT start and canopen's 402 setup; then the first TPDO1 (statusword) fills its cache."""
    node.nmt.wait_for_heartbeat(1.0)
    node.nmt.state = "OPERATIONAL"
    node.setup_402_state_machine()
    node.tpdo[1].wait_for_reception(1.0)


def _frames(bus: can.BusABC, seconds: float) -> list[can.Message]:
    out, end = [], time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        if (m := bus.recv(left)) is not None:
            out.append(m)
    return out


def test_boot_up_then_heartbeats(drive):
    frames = _frames(drive.listen, 0.35)
    heard = [(m.arbitration_id, bytes(m.data)) for m in frames if m.arbitration_id >= 0x700]
    # boot-up first (fw_init), then pre-operational heartbeats at 0x1017 = 100 ms
    assert heard[:3] == [(0x701, b"\x00"), (0x702, b"\x00"), (0x703, b"\x00")]
    beats = [h for h in heard[3:] if h[0] == 0x701]
    assert beats and all(d == b"\x7f" for _, d in beats)
    assert 2 <= len(beats) <= 4


def test_nmt_start_stop_pre_operational(drive, network):
    node = _node(network)
    node.nmt.wait_for_heartbeat(1.0)
    assert node.nmt.state == "PRE-OPERATIONAL"
    for state in ("OPERATIONAL", "STOPPED", "PRE-OPERATIONAL"):
        node.nmt.state = state
        time.sleep(0.25)  # the next heartbeat tells
        node.nmt.wait_for_heartbeat(1.0)
        assert node.nmt.state == state


def test_402_state_machine_enable_and_back(drive, network):
    node = _node(network)
    _operational(node)
    assert node.state == "SWITCH ON DISABLED"
    for state in ("READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED"):
        node.state = state
        assert node.state == state
    assert drive.board.table_read(0, 64, 1) == 1  # Torque Enable on the Dynamixel face too
    node.state = "SWITCH ON DISABLED"
    assert node.state == "SWITCH ON DISABLED"
    assert drive.board.table_read(0, 64, 1) == 0


def test_fault_and_its_reset(drive, network):
    node = _node(network)
    _operational(node)
    node.op_mode = "PROFILED POSITION"
    node.state = "OPERATION ENABLED"
    # a blocked shaft: a load of the motor's stall torque Kt V / R holds it against full PWM
    # (more would drive it backwards, fast: not a stall) -> overload after 1 s
    m = drive.board.drives[0].motor
    drive.board.set_load_torque(0, m.Kt_Nm_per_A * m.V_supply_V / m.R_ohm)
    node.sdo[0x607A].raw = 50000
    node.controlword = 0x0F
    node.controlword = 0x1F
    deadline = time.monotonic() + 3.0
    while not node.is_faulted() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert node.state == "FAULT"
    assert node.sdo[0x1001].raw & 0x02  # error register: current
    assert node.sdo[0x603F].raw == 0x2310  # error code: continuous over-current
    assert drive.board.axis_state(0).duty == 0  # the fault reaction took torque off
    drive.board.set_load_torque(0, 0.0)
    node.reset_from_fault()  # canopen: fault reset edge, then on to OPERATION ENABLED
    assert node.state == "OPERATION ENABLED"
    assert drive.board.axis_state(0).hardware_error_status == 0
    assert node.sdo[0x603F].raw == 0
    node.state = "SWITCH ON DISABLED"


def test_profile_position_move_reached(drive, network):
    """canopen's common idiom: the target by SDO, then the new set-point by controlword (which
    BaseNode402 sends as RPDO1, the controlword alone in CiA 402's predefined set: no stale
    target beside it)."""
    node = _node(network, 2)
    _operational(node)
    node.op_mode = "PROFILED POSITION"
    node.sdo["Profile velocity"].raw = 20000
    node.sdo["Profile acceleration"].raw = 200000
    node.state = "OPERATION ENABLED"
    node.sdo[0x607A].raw = 3000
    node.controlword = 0x0F
    node.controlword = 0x1F  # new set-point: 0 -> 1 edge
    deadline = time.monotonic() + 1.0  # (the next TPDO1 may have left before the RPDO came)
    while not node.statusword & 0x1000 and time.monotonic() < deadline:
        node.check_statusword()
    assert node.statusword & 0x1000  # set-point acknowledged (a fresh TPDO1)
    deadline = time.monotonic() + 3.0
    while not node.statusword & 0x0400 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert node.statusword & 0x0400  # target reached
    assert abs(node.sdo["Position actual value"].raw - 3000) <= 8
    assert abs(drive.board.axis_state(1).present_position - 3000) <= 8
    node.state = "SWITCH ON DISABLED"


SAVE, LOAD = 0x65766173, 0x64616F6C  # 0x1010 / 0x1011 signatures "save" / "load"


def _remap(node: canopen.BaseNode402) -> None:
    """RPDO1 = controlword + target position (one frame a set-point); TPDO4 = statusword +
    position actual + mode display, enabled; written with canopen's pdo.save()."""
    node.rpdo.read()
    node.tpdo.read()
    node.rpdo[1].clear()
    node.rpdo[1].add_variable(0x6040)
    node.rpdo[1].add_variable(0x607A)
    node.tpdo[4].clear()
    for index in (0x6041, 0x6064, 0x6061):
        node.tpdo[4].add_variable(index)
    node.tpdo[4].enabled = True
    node.tpdo[4].event_timer = 20
    node.rpdo.save()
    node.tpdo.save()


def test_remap_with_canopen_survives_store_and_reset_node(drive, network):
    """A remap made with canopen (pdo.save(): disable, sub 0 = 0, entries, count, enable) takes
    effect, is stored by 0x1010 and is what the drive comes back with after NMT reset node; a
    master reading the PDOs anew finds it. 0x1011 brings the predefined set back."""
    node = _node(network)
    node.nmt.wait_for_heartbeat(1.0)
    _remap(node)
    node.sdo[0x1010][1].raw = SAVE
    node.nmt.state = "RESET"
    node.nmt.wait_for_bootup(2.0)
    node.rpdo.read()
    node.tpdo.read()
    assert [v.index for v in node.rpdo[1]] == [0x6040, 0x607A]
    assert node.tpdo[4].enabled and [v.index for v in node.tpdo[4]] == [0x6041, 0x6064, 0x6061]
    node.nmt.state = "OPERATIONAL"
    node.setup_402_state_machine()
    node.op_mode = "PROFILED POSITION"
    node.state = "OPERATION ENABLED"
    for cw in (0x0F, 0x1F):  # controlword + target in the remapped RPDO1
        node.rpdo[1]["Controlword"].raw = cw
        node.rpdo[1]["Target position"].raw = 1500
        node.rpdo[1].transmit()
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        node.tpdo[4].wait_for_reception(0.5)
        if abs(node.tpdo[4]["Position actual value"].raw - 1500) <= 8:
            break
    assert abs(node.tpdo[4]["Position actual value"].raw - 1500) <= 8
    assert node.tpdo[4]["Modes of operation display"].raw == 1
    assert len(node.tpdo[4].data) == 7
    node.state = "SWITCH ON DISABLED"
    node.sdo[0x1011][1].raw = LOAD
    node.nmt.state = "RESET"
    node.nmt.wait_for_bootup(2.0)
    node.rpdo.read()
    node.tpdo.read()
    assert [v.index for v in node.rpdo[1]] == [0x6040]
    assert not node.tpdo[4].enabled


@pytest.mark.parametrize(
    ("index", "sub", "data", "code"),
    [
        (0x2FFF, 0, None, 0x06020000),  # no such object
        (0x1018, 9, None, 0x06090011),  # no such sub-index
        (0x6041, 0, b"\x00\x00", 0x06010002),  # statusword is read-only
        (0x6040, 0, b"\x00\x00\x00\x00", 0x06070010),  # 4 bytes to a U16
        (0x6060, 0, b"\x05", 0x06090030),  # mode 5 is not in 0x6502
        (0x1010, 1, b"evas", 0x08000020),  # the signature is b"save" (0x65766173)
        (0x1A00, 0, b"\x00", 0x08000022),  # the mapping of a valid PDO
    ],
)
def test_sdo_aborts(drive, network, index, sub, data, code):
    node = _node(network, 3)
    with pytest.raises(canopen.SdoAbortedError) as info:
        if data is None:
            node.sdo.upload(index, sub)
        else:
            node.sdo.download(index, sub, data)
    assert info.value.code == code


def test_logged_traffic_reads_back(drive, network, tmp_path):
    """python-can's Logger (ASC here) records a session; LogReader decodes it and the frames are
    the session's: boot-up, heartbeats, SDO both ways, TPDOs, NMT."""
    path = tmp_path / "session.asc"
    log_bus = can.Bus(interface="virtual", channel=drive.channel)
    logger = can.Logger(str(path))
    notifier = can.Notifier(log_bus, [logger])
    try:
        node = _node(network)
        node.nmt.state = "OPERATIONAL"
        node.sdo["Device type"].raw  # noqa: B018 -- an SDO upload, for the log
        time.sleep(0.3)
    finally:
        notifier.stop()
        logger.stop()
        log_bus.shutdown()
    frames = list(can.LogReader(str(path)))
    ids = {m.arbitration_id for m in frames}
    assert {0x000, 0x601, 0x581, 0x701, 0x181} <= ids
    nmt = next(m for m in frames if m.arbitration_id == 0x000)
    assert bytes(nmt.data) == b"\x01\x01"
    sdo = next(m for m in frames if m.arbitration_id == 0x581)
    assert bytes(sdo.data[:4]) == b"\x43\x00\x10\x00" and int.from_bytes(sdo.data[4:], "little") \
        == 0x00020192
    beats = [bytes(m.data) for m in frames if m.arbitration_id == 0x701]
    assert b"\x05" in beats  # operational heartbeat after the NMT start
    # one sender's frames in its order (the board's; the master's thread stamps its own apart)
    board = [m.timestamp for m in frames if m.arbitration_id not in (0x000, 0x601)]
    assert board == sorted(board)


def test_lockstep_can_frames_at_virtual_time(board):
    """Board.can_write/can_read: the answer is there at the same virtual time; heartbeats come
    every 0x1017 = 100 ms of virtual time exactly."""
    assert board.can_read() == [(0x701, b"\x00"), (0x702, b"\x00"), (0x703, b"\x00")]
    board.can_write(0x603, bytes([0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0]))  # upload 0x1018:2
    (answer,) = board.can_read()
    assert answer[0] == 0x583 and answer[1][:4] == bytes([0x43, 0x18, 0x10, 0x02])
    assert int.from_bytes(answer[1][4:], "little") == 18498  # product code = model number
    beats = []
    for _ in range(1000):  # 1 s, one control tick at a time
        board.step(board.tick_s)
        beats += [round(board.time_s, 3) for cob, _ in board.can_read() if cob == 0x701]
    assert beats == [round(0.1 * k, 3) for k in range(1, 11)]
    with pytest.raises(ValueError, match="not a classic CAN frame"):
        board.can_write(0x800, b"")
    with pytest.raises(ValueError, match="not a classic CAN frame"):
        board.can_write(0x601, bytes(9))


def _sdo(board: Board, node: int, request: bytes) -> bytes:
    """One SDO request to node on a lockstep board; the server's answer."""
    board.can_write(0x600 + node, request)
    for _ in range(200):
        board.step(0.001)
        for cob_id, data in board.can_read():
            if cob_id == 0x580 + node:
                return data
    raise AssertionError(f"node {node}: no SDO answer to {request.hex(' ')}")


def test_sixth_node_stores_above_the_control_tables():
    """On the 6-axis virtual board node 6 stores its parameters (0x1010) where no control table's
    slot lies (the layout once put nodes 4..6 below address 0, over the slots, or nowhere) and
    comes back with them after reset node."""
    with Board(axes=6) as board:
        board.step(0.01)
        slots = board.eeprom()[:1024]
        assert _sdo(board, 6, bytes([0x2B, 0x17, 0x10, 0, 0xE8, 0x03, 0, 0]))[0] == 0x60
        assert _sdo(board, 6, bytes([0x23, 0x10, 0x10, 1]) + SAVE.to_bytes(4, "little"))[0] == 0x60
        board.step(0.01)
        image = board.eeprom()
        assert image[:1024] == slots  # the slots and the profiles' records untouched
        assert image[1024 + 5 * 216:1024 + 5 * 216 + 2] == b"CO"
        board.can_write(0x000, bytes([0x81, 6]))  # NMT reset node 6
        board.step(0.05)
        board.can_read()
        answer = _sdo(board, 6, bytes([0x40, 0x17, 0x10, 0, 0, 0, 0, 0]))
        assert answer[0] == 0x4B and int.from_bytes(answer[4:6], "little") == 1000
