"""The device API against the realtime emulator, through its pty only (tests/conftest.py)."""

import time

import pytest

import host
from host import control_table as ct
from host.dynamixel.client import DynamixelClient
from host.transport import open_transport

TOL = 40  # counts; the default gains settle well inside this


@pytest.fixture
def dev(emulator):
    with host.connect(emulator.port) as device:
        yield device
        # leave the shared emulator as found: watchdog off, no profile, torque off, at home
        device.set_watchdog(0)
        for i in device.axes:
            device.client.write_item(i, "profile_velocity", 0)
        device.enable()
        device.sync_goals(dict.fromkeys(device.axes, 0))
        device.wait_reached(tol=TOL, timeout=10)
        device.disable()


def test_connect_finds_the_three_axes_with_their_joints(dev):
    assert sorted(dev.axes) == [1, 2, 3]
    for axis in dev.axes.values():
        assert axis.info.model == ct.CT_MODEL_NUMBER
        assert axis.info.firmware == ct.CT_FIRMWARE_VERSION
        assert axis.mode() == "position"
    assert [dev.axis(i).joint.name for i in (1, 2, 3)] == ["base", "shoulder", "elbow"]
    with pytest.raises(host.UnknownAxis, match="unknown ID 9"):
        dev.axis(9)


def test_goal_in_radians_is_reached(dev):
    axis = dev.axis(1)
    axis.enable()
    counts = axis.goal_position(rad=0.25)
    assert counts == round(0.25 * 2048 * 66 / (2 * 3.141592653589793))
    state = axis.wait_reached(tol=TOL, timeout=5)
    assert abs(state.position - counts) <= TOL
    assert state.position_rad == pytest.approx(0.25, abs=TOL / axis.joint.counts_per_rad)
    assert dev.client.read_item(1, "goal_position") == counts


def test_sync_goals_move_all_axes_at_once(dev):
    dev.enable()
    goals = {1: 8000, 2: -6000, 3: 12000}
    dev.sync_goals(goals)
    t0 = time.monotonic()
    seen_moving = set()  # a state read right away may precede the firmware's next tick: watch
    states = dev.wait_reached(tol=TOL, timeout=5, on_poll=lambda polled, _: seen_moving.update(
        i for i, s in polled.items() if s.moving or s.velocity))
    assert time.monotonic() - t0 < 5
    assert seen_moving == set(goals)  # every axis was seen on its way, not only one
    for i, g in goals.items():
        assert abs(states[i].position - g) <= TOL
        assert states[i].hardware_error == 0


def test_wait_reached_sleeps_between_polls_and_gives_up_with_wait_timeout(dev):
    dev.axis(2).disable()
    polls = []
    t0 = time.monotonic()
    with pytest.raises(host.WaitTimeout, match=r"ID 2 is \d+ counts from 50000"):
        dev.wait_reached(
            {2: 50_000},
            tol=1,
            timeout=0.3,
            poll_s=0.05,
            on_poll=lambda states, elapsed: polls.append(elapsed),
        )
    assert 0.3 <= time.monotonic() - t0 < 0.6
    assert 5 <= len(polls) <= 8  # one poll per 50 ms, not a busy loop


def test_goals_outside_joint_limits_are_refused_before_sending(dev):
    with pytest.raises(host.ValueOutOfRange, match=r"joint shoulder \(ID 2\)"):
        dev.sync_goals_rad({2: 2.0})
    with pytest.raises(host.ValueOutOfRange, match="joint base"):
        dev.axis(1).goal_position(10**7)


def test_fractions_and_nonsense_arguments_are_refused_before_sending(dev):
    """The wire carries whole device units: 1.5 counts is refused, not sent as 1; a whole float
    goes as its integer. A wait with a negative tolerance or a link with no timeout is refused."""
    dev.client.write_item(1, "goal_position", 7)
    dev.client.write_item(1, "profile_velocity", 0)
    with pytest.raises(host.UsageError, match="goal_position takes an integer.*1.5"):
        dev.axis(1).goal_position(1.5)
    with pytest.raises(host.UsageError, match="goal_position takes an integer"):
        dev.sync_goals({1: 2.5})
    with pytest.raises(host.UsageError, match="profile_velocity takes an integer"):
        dev.client.write_item(1, "profile_velocity", 2.5)
    assert dev.client.read_item(1, "goal_position") == 7
    assert dev.client.read_item(1, "profile_velocity") == 0
    dev.sync_goals({1: 8.0})
    assert dev.goals[1] == 8 and type(dev.goals[1]) is int
    assert dev.client.read_item(1, "goal_position") == 8
    with pytest.raises(host.UsageError, match="tol must be zero or more"):
        dev.wait_reached({1: 8}, tol=-1)
    for kw, what in (({"timeout_s": 0}, "timeout_s"), ({"timeout_s": float("nan")}, "timeout_s"),
                     ({"baudrate": 0}, "baudrate")):
        with pytest.raises(host.UsageError, match=what):
            host.connect("loop://", **kw)


def test_device_refuses_goals_beyond_its_position_limit(dev):
    limit = dev.client.read_item(1, "max_position_limit")
    with pytest.raises(host.DataLimitError) as info:
        dev.client.write_item(1, "goal_position", limit + 1)
    assert info.value.id == 1 and info.value.instruction == "WRITE"


def test_precise_device_errors(dev):
    with pytest.raises(host.AccessError):  # read-only item
        dev.client.write(1, ct.PRESENT_POSITION.address, b"\x00\x00\x00\x00")
    dev.axis(3).enable()
    with pytest.raises(host.AccessError):  # EEPROM with torque on
        dev.client.write_item(3, "operating_mode", 4)
    with pytest.raises(host.DataRangeError):
        dev.client.write(3, ct.TORQUE_ENABLE.address, b"\x07")
    with pytest.raises(host.NoResponse, match="ID 9"):
        dev.client.ping(9)


def test_set_mode_switches_torque_off_for_the_eeprom_write(dev):
    axis = dev.axis(3)
    axis.enable()
    axis.set_mode("extended_position")
    try:
        assert axis.mode() == "extended_position"
        assert axis.read("torque_enable") == 1
    finally:
        axis.set_mode("position")
    assert axis.mode() == "position"


def test_watchdog_stops_a_silent_host_and_refuses_goals_until_cleared(dev):
    axis = dev.axis(1)
    axis.write("profile_velocity", 20_000)  # counts/s: the move below takes ~2 s
    axis.enable()
    dev.set_watchdog(0.1, ids=[1])
    assert axis.read("bus_watchdog") == 5  # x20 ms
    axis.goal_position(40_000)
    time.sleep(0.4)  # silence: no packet for 4x the watchdog period
    first = axis.state()
    assert axis.read("bus_watchdog") == -1
    time.sleep(0.2)
    second = axis.state()
    assert abs(second.position - first.position) < 200  # stopped, holding
    assert second.position < 40_000 - 5_000  # well short of the goal
    with pytest.raises(host.DataRangeError):
        axis.goal_position(0)
    dev.set_watchdog(0, ids=[1])
    assert axis.read("bus_watchdog") == 0
    axis.goal_position(0)  # accepted again


def test_reg_write_waits_for_action(dev):
    axis = dev.axis(2)
    axis.enable()
    dev.client.reg_write(2, ct.GOAL_POSITION.address, ct.GOAL_POSITION.encode(5000))
    assert axis.read("registered_instruction") == 1
    time.sleep(0.1)
    assert abs(axis.state().position) < TOL
    dev.client.action()
    state = dev.wait_reached({2: 5000}, tol=TOL, timeout=5)[2]
    assert abs(state.position - 5000) <= TOL
    assert axis.read("registered_instruction") == 0


def test_bulk_read_and_write(dev):
    dev.client.bulk_write(
        [
            (1, ct.LED.address, b"\x01"),
            (2, ct.PROFILE_VELOCITY.address, ct.PROFILE_VELOCITY.encode(1234)),
        ]
    )
    got = dev.client.bulk_read([(1, ct.LED.address, 1), (2, ct.PROFILE_VELOCITY.address, 4)])
    assert got == {1: b"\x01", 2: ct.PROFILE_VELOCITY.encode(1234)}
    dev.client.write_item(1, "led", 0)


def test_factory_reset_and_reboot(emulator):
    with DynamixelClient(open_transport(emulator.port)) as client:
        client.write_item(2, "return_delay_time", 7)
        client.factory_reset(2, 0x02)  # all but ID and baud rate
        assert client.read_item(2, "return_delay_time") == ct.RETURN_DELAY_TIME.default
        assert client.ping(2).id == 2
        client.write_item(2, "torque_enable", 1)
        client.reboot(2)
        time.sleep(0.05)
        assert client.read_item(2, "torque_enable") == 0


def test_nothing_behind_a_port_is_no_response(tmp_path):
    import os

    master, slave = os.openpty()
    try:
        with pytest.raises(host.NoResponse, match="no device answered"):
            host.connect(os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)
    with pytest.raises(host.PortNotFound):
        host.connect(str(tmp_path / "nope"))
