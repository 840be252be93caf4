"""ROBOTIS's dynamixel_easy_sdk (dynamixel-sdk 4.1) drives emulated X-series servos as it drives
real ones: it keys everything on the Model Number PING returns (its own control-table files per
model), so this is what the compatibility profiles are for.  Connector, createMotor and
createAllMotors, the group executor (sync and bulk reads/writes), Drive Mode (direction, time-based
profile), reboot and factory reset."""

from __future__ import annotations

import time

import pytest

from tests.conftest import start_emulator

easy = pytest.importorskip("dynamixel_easy_sdk")

BAUD = 57_600  # the X series' factory rate (Baud Rate 1)
MODELS = {1: ("xm430-w350", "xm430_w350.model"), 2: ("xl430-w250", "xl430_w250.model"),
          3: ("xl330-m288", "xl330_m288.model")}  # the model file easy_sdk picks
POSITION_TOLERANCE = 20  # position units (4096/rev), the SDK examples' moving threshold
REACH_TIMEOUT_S = 10.0
VELOCITY_LIMIT, PROFILE_ACCELERATION, PROFILE_VELOCITY = 44, 108, 112


@pytest.fixture(scope="module")
def servos():
    spec = ",".join(f"{dxl_id}={name}" for dxl_id, (name, _) in MODELS.items())
    # a geared drive: an output speed like the servos' (tests/test_dynamixel_sdk_examples.py)
    emu = start_emulator("--axes", "3", "--model", spec, "--motor", "maxon-re65-48v-tp050-66")
    yield emu
    emu.stop()


@pytest.fixture
def connector(servos, monkeypatch):
    import dynamixel_sdk.port_handler

    # as conftest.sdk_latency: a loaded CI machine may deschedule the emulator beyond 2 x 16 ms
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 125)
    c = easy.Connector(servos.port, BAUD)
    for dxl_id in MODELS:
        c.reboot(dxl_id)  # torque off, RAM at its defaults
    yield c
    c.closePort()


def wait_positions(executor, motors, goals) -> list[int]:
    deadline = time.monotonic() + REACH_TIMEOUT_S
    while True:
        for m in motors:
            executor.addCmd(m.stageGetPresentPosition())
        present = executor.executeRead()
        executor.clearStagedReadCommands()
        if all(abs(p - g) <= POSITION_TOLERANCE for p, g in zip(present, goals, strict=True)):
            return present
        assert time.monotonic() < deadline, (present, goals)
        time.sleep(0.02)


def test_create_all_motors_finds_each_model(connector):
    motors = connector.createAllMotors()
    assert [(m.id, m.model_name) for m in motors] == [(k, v[1]) for k, v in MODELS.items()]
    assert [m.getOperatingMode() for m in motors] == [easy.OperatingMode.POSITION] * 3
    assert connector.createMotor(2).getVelocityLimit() == 265  # the XL430-W250's factory value


def test_group_executor_moves_every_servo(connector):
    motors = connector.createAllMotors()
    executor = connector.createGroupExecutor()
    for m in motors:
        executor.addCmd(m.stageEnableTorque())
    executor.executeWrite()  # one SYNC WRITE
    executor.clearStagedWriteCommands()
    goals = [1024, 3072, 2048]
    for m, goal in zip(motors, goals, strict=True):
        executor.addCmd(m.stageSetGoalPosition(goal))
    executor.executeWrite()
    executor.clearStagedWriteCommands()
    wait_positions(executor, motors, goals)
    executor.addCmd(motors[0].stageGetPresentPosition())  # a bulk read: other items, other sizes
    executor.addCmd(motors[1].stageIsTorqueOn())
    position, torque = executor.executeRead()
    assert abs(position - 1024) <= POSITION_TOLERANCE and torque == 1


def test_reverse_direction_turns_the_shaft_the_other_way(connector):
    """Drive Mode bit 0: the servo turns to +1024 in its reversed frame; back in the normal one,
    the same shaft angle reads -1024."""
    m = connector.createMotor(1)
    m.setOperatingMode(easy.OperatingMode.EXTENDED_POSITION)
    m.setDirection(easy.Direction.REVERSE)
    m.enableTorque()
    m.setGoalPosition(1024)
    executor = connector.createGroupExecutor()
    wait_positions(executor, [m], [1024])
    m.disableTorque()
    m.setDirection(easy.Direction.NORMAL)
    assert abs(m.getPresentPosition() + 1024) <= POSITION_TOLERANCE


def test_time_based_profile_takes_the_given_time(connector):
    """Drive Mode bit 2: Profile Velocity is the move's duration (ms); a move of half a turn
    that takes 1.5 s is still under way at 0.5 s, then arrives."""
    m = connector.createMotor(1)
    m.setProfileConfiguration(easy.ProfileConfiguration.TIME_BASED)
    connector.write4ByteData(1, PROFILE_VELOCITY, 1500)
    connector.write4ByteData(1, PROFILE_ACCELERATION, 300)
    m.enableTorque()
    start = m.getPresentPosition()
    m.setGoalPosition(start + 2048)
    time.sleep(0.5)
    midway = m.getPresentPosition()
    assert start + 100 < midway < start + 2048 - 100, (start, midway)
    wait_positions(connector.createGroupExecutor(), [m], [start + 2048])


def test_reboot_and_factory_reset(connector):
    m = connector.createMotor(3)
    m.setVelocityLimit(100)
    m.enableTorque()
    m.reboot()
    assert m.isTorqueOn() == 0 and m.getVelocityLimit() == 100  # EEPROM kept, torque off
    m.factoryResetExceptID()
    time.sleep(0.2)
    m = connector.createMotor(3)
    assert m.getVelocityLimit() == 445  # the XL330-M288's factory value
    with pytest.raises(easy.DxlRuntimeError):
        m.setVelocityLimit(100_000)  # beyond its range: the servo's Data Range error
