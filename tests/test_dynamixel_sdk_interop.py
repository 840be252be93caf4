"""The unmodified ROBOTIS dynamixel_sdk drives the emulated device over its pty, as it would drive
three X-series servos: PortHandler + PacketHandler(2.0), ping, torque on, GroupSyncWrite goal
positions, GroupSyncRead present positions until the goals are reached, and the protocol's errors
as the SDK reports them."""

from __future__ import annotations

import time

import pytest

from host.control_table import CT_FIRMWARE_VERSION, CT_MODEL_NUMBER, CT_POSITION_LIMIT

dxl = pytest.importorskip("dynamixel_sdk")

IDS = (1, 2, 3)
BAUD = 1_000_000
# control-table addresses (firmware/core/control_table.def)
OPERATING_MODE, TORQUE_ENABLE, LED, GOAL_POSITION = 11, 64, 65, 116
MOVING, MOVING_STATUS, PRESENT_POSITION = 122, 123, 132
IN_POSITION = 0x01  # Moving Status bit 0
MODE_POSITION = 3
PRESENT_INPUT_VOLTAGE, MODEL_NUMBER, REGISTERED_INSTRUCTION = 144, 0, 69
# A goal is reached when every axis is within this many counts of it (x4 counts at the motor
# shaft, 2048 per revolution of the seed-004 motor's 512-line encoder: 0.35 degree).
POSITION_TOLERANCE_COUNTS = 2
SETTLE_TIMEOUT_S = 5.0  # rest after reaching: the creep ends ~1.2 s after the step (factory gains)
REACH_TIMEOUT_S = 10.0  # wall-clock bound; the moves below settle in well under a second


# generated from control_table.def (tests/test_host_control_table.py keeps it in step)
MODEL, FIRMWARE, POSITION_LIMIT = CT_MODEL_NUMBER, CT_FIRMWARE_VERSION, CT_POSITION_LIMIT


def signed32(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


@pytest.fixture
def sdk(emulator, sdk_latency):
    """PortHandler and PacketHandler(2.0) on the session's emulator, opened as any SDK program
    opens a U2D2; the axes start rebooted in position mode and end with torque off."""
    port = dxl.PortHandler(emulator.port)
    assert port.openPort()
    assert port.setBaudRate(BAUD)
    ph = dxl.PacketHandler(2.0)
    assert ph.reboot(port, dxl.BROADCAST_ID) == (dxl.COMM_SUCCESS, 0)
    for dxl_id in IDS:
        ok(ph.write1ByteTxRx(port, dxl_id, OPERATING_MODE, MODE_POSITION))
    yield port, ph
    ph.write1ByteTxOnly(port, dxl.BROADCAST_ID, TORQUE_ENABLE, 0)
    ph.write1ByteTxOnly(port, dxl.BROADCAST_ID, LED, 0)
    port.closePort()


def ok(result) -> None:
    """A TxRx result tuple (..., comm, error) with success and no error."""
    *_, comm, error = result
    assert (comm, error) == (dxl.COMM_SUCCESS, 0), (comm, error)


def test_sdk_pings_the_three_axes(sdk):
    port, ph = sdk
    for dxl_id in IDS:
        model, comm, error = ph.ping(port, dxl_id)
        assert (model, comm, error) == (MODEL, dxl.COMM_SUCCESS, 0)
    found, comm = ph.broadcastPing(port)
    assert comm == dxl.COMM_SUCCESS
    assert found == {dxl_id: [MODEL, FIRMWARE] for dxl_id in IDS}
    _, comm, _ = ph.ping(port, 9)
    assert comm == dxl.COMM_RX_TIMEOUT


def test_sdk_sync_write_goals_and_sync_read_them_reached(sdk):
    port, ph = sdk
    for dxl_id in IDS:
        ok(ph.write1ByteTxRx(port, dxl_id, TORQUE_ENABLE, 1))
    goals = {1: 2048, 2: -1024, 3: 512}  # one turn forward, half a turn back, a quarter
    writer = dxl.GroupSyncWrite(port, ph, GOAL_POSITION, 4)
    for dxl_id, goal in goals.items():
        assert writer.addParam(dxl_id, list((goal & 0xFFFFFFFF).to_bytes(4, "little")))
    assert writer.txPacket() == dxl.COMM_SUCCESS

    reader = dxl.GroupSyncRead(port, ph, PRESENT_POSITION, 4)
    for dxl_id in IDS:
        assert reader.addParam(dxl_id)
    deadline = time.monotonic() + REACH_TIMEOUT_S
    while True:
        assert reader.txRxPacket() == dxl.COMM_SUCCESS
        assert all(reader.isAvailable(i, PRESENT_POSITION, 4) for i in IDS)
        present = {i: signed32(reader.getData(i, PRESENT_POSITION, 4)) for i in IDS}
        if all(abs(present[i] - goals[i]) <= POSITION_TOLERANCE_COUNTS for i in IDS):
            break
        assert time.monotonic() < deadline, f"goals {goals}, present {present}"
        time.sleep(0.02)
    # and they come to rest there. The approach overshoots and the integrator creeps the last counts
    # back against Coulomb friction, stick-slip: a count can flicker across the tolerance's edge
    # and Moving can read 0 between slips, so one reading of either is not rest. Rest is a snapshot
    # (one SYNC_READ of Moving..Present Position) with Moving 0, In-Position set and the goal within
    # tolerance, whose positions the previous snapshot saw too.
    rest = dxl.GroupSyncRead(port, ph, MOVING, PRESENT_POSITION + 4 - MOVING)
    for dxl_id in IDS:
        assert rest.addParam(dxl_id)
    deadline = time.monotonic() + SETTLE_TIMEOUT_S
    previous: dict[int, int] = {}
    while True:
        assert rest.txRxPacket() == dxl.COMM_SUCCESS
        assert all(rest.isAvailable(i, MOVING, PRESENT_POSITION + 4 - MOVING) for i in IDS)
        present = {i: signed32(rest.getData(i, PRESENT_POSITION, 4)) for i in IDS}
        still = {i: rest.getData(i, MOVING, 1) == 0
                 and rest.getData(i, MOVING_STATUS, 1) & IN_POSITION for i in IDS}
        if present == previous and all(
            still[i] and abs(present[i] - goals[i]) <= POSITION_TOLERANCE_COUNTS for i in IDS
        ):
            break
        assert time.monotonic() < deadline, f"goals {goals}, present {present}, still {still}"
        previous = present
        time.sleep(0.05)
    for dxl_id, goal in goals.items():
        assert signed32(ph.read4ByteTxRx(port, dxl_id, GOAL_POSITION)[0]) == goal


def test_sdk_bulk_read_and_write(sdk):
    port, ph = sdk
    writer = dxl.GroupBulkWrite(port, ph)
    assert writer.addParam(2, LED, 1, [1])
    assert writer.addParam(3, LED, 1, [1])
    assert writer.txPacket() == dxl.COMM_SUCCESS
    reader = dxl.GroupBulkRead(port, ph)
    assert reader.addParam(1, PRESENT_INPUT_VOLTAGE, 2)
    assert reader.addParam(2, LED, 1)
    assert reader.addParam(3, MODEL_NUMBER, 2)
    assert reader.txRxPacket() == dxl.COMM_SUCCESS
    assert reader.getData(1, PRESENT_INPUT_VOLTAGE, 2) > 0
    assert reader.getData(2, LED, 1) == 1
    assert reader.getData(3, MODEL_NUMBER, 2) == MODEL


def test_sdk_reg_write_and_broadcast_action(sdk):
    """Registered writes on two axes start together on one broadcast ACTION. (The SDK never
    waits for a status after ACTION, so a unicast ACTION's status, which the e-manual documents
    and the device sends, would be left in the SDK's input for its next read to trip over.)"""
    port, ph = sdk
    assert ph.write1ByteTxOnly(port, dxl.BROADCAST_ID, LED, 0) == dxl.COMM_SUCCESS
    for dxl_id in (1, 3):
        ok(ph.regWriteTxRx(port, dxl_id, LED, 1, [1]))
        assert ph.read1ByteTxRx(port, dxl_id, REGISTERED_INSTRUCTION) == (1, dxl.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.action(port, dxl.BROADCAST_ID) == dxl.COMM_SUCCESS
    for dxl_id, led in ((1, 1), (2, 0), (3, 1)):
        assert ph.read1ByteTxRx(port, dxl_id, LED) == (led, dxl.COMM_SUCCESS, 0)


def test_sdk_sees_the_protocol_errors(sdk):
    port, ph = sdk
    from dynamixel_sdk import protocol2_packet_handler as p2

    comm, error = ph.write4ByteTxRx(port, 1, GOAL_POSITION, POSITION_LIMIT + 1)
    assert (comm, error) == (dxl.COMM_SUCCESS, p2.ERRNUM_DATA_LIMIT)
    assert ph.getRxPacketError(error) == "[RxPacketError] The data value exceeds the limit value!"
    comm, error = ph.write2ByteTxRx(port, 2, MODEL_NUMBER, 1)
    assert (comm, error) == (dxl.COMM_SUCCESS, p2.ERRNUM_ACCESS)
    comm, error = ph.write1ByteTxRx(port, 3, TORQUE_ENABLE, 2)
    assert (comm, error) == (dxl.COMM_SUCCESS, p2.ERRNUM_DATA_RANGE)
