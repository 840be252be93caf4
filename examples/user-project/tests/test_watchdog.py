"""Second test: my loop survives a bus watchdog trip. On the lockstep board the test owns the
clock, so the host's stall is exactly as long as the test says, every run."""

import pytest
from host.errors import DataRangeError
from host.testing import assert_device_error, assert_reached

from mybot.loop import GoalLoop

PERIOD_S = 0.02  # the loop's cycle


def run(loop, board, goals, seconds):
    """The loop cycling for `seconds` of board time."""
    for _ in range(round(seconds / PERIOD_S)):
        loop.step(goals)
        board.step(PERIOD_S)


@pytest.mark.hilbridge(axes=2)
def test_loop_recovers_from_a_watchdog_trip(hilbridge_board):
    dev = hilbridge_board.device()
    loop = GoalLoop(dev, watchdog_s=0.1)
    loop.start()
    run(loop, hilbridge_board, {1: 1500, 2: 1500}, 0.5)
    assert loop.trips == 0
    hilbridge_board.step(0.3)  # the host stalls for 0.3 s: the watchdog (0.1 s) trips
    with assert_device_error(DataRangeError):  # goals are refused while it is tripped ...
        dev.axis(1).goal_position(1500)
    run(loop, hilbridge_board, {1: 3000, 2: -500}, 0.5)  # ... the loop re-arms, goes on
    assert loop.trips == 2  # once per axis
    assert_reached(hilbridge_board, {1: 3000, 2: -500}, tol=20, within_s=0)


@pytest.mark.hilbridge(axes=1)
def test_the_axis_wins_back_a_load_on_its_shaft(hilbridge_board):
    dev = hilbridge_board.device()
    dev.enable()
    dev.sync_goals({1: 1000})
    assert_reached(hilbridge_board, {1: 1000}, tol=20, within_s=1.0)
    hilbridge_board.set_load_torque(0, 0.01)  # N m at the motor shaft, opposing forward motion
    hilbridge_board.step(0.02)
    assert hilbridge_board.axis_state(0).count < 900  # the load pushes the shaft back ...
    assert_reached(hilbridge_board, {1: 1000}, tol=5, within_s=1.0)  # ... the loop wins it back
