"""The impedance loop over the wire (host/arm/impedance_loop.py) against the emulated firmware: on
the lockstep board of `hilbridge emulate --robot seed3dof` (its UART paced at 1 Mbit/s, the
host's time the board's), and in realtime through the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from host import control_table as ct
from host.arm.impedance import Gains, ImpedanceController
from host.arm.impedance_loop import LoopStalled, WireLoop
from host.cli import main
from host.dynamixel.client import DynamixelClient
from host.dynamixel.device import DynamixelDevice
from host.robot import Robot, load_description
from host.tuning.lockstep import LockstepTransport
from sim_device.robot import robot_board

DESC = load_description("seed3dof")
MODEL = DESC.model()
DRIVES = [j.drive for j in MODEL.joints]


@pytest.fixture
def arm():
    """The seed arm's lockstep board and a Device on its wire; the arm starts at q = 0 (stretched
    out along x: the largest gravity load)."""
    with robot_board(MODEL, paced_uart=True) as board:
        transport = LockstepTransport(board, baudrate=1_000_000, quantum_s=board.step_s)
        dev = DynamixelDevice(DynamixelClient(transport, reply_timeout_s=0.01),
                              robot=Robot.of(DESC), ids=[1, 2, 3])
        yield board, transport, dev


def _hold_here(loop):
    x = loop.controller.chain.position(loop.joints()[0])
    return lambda t: (x, np.zeros(3))


def test_gravity_compensation_holds_the_arm_in_current_mode(arm):
    """k = b = i = 0: the loop sends only the gravity currents (shoulder 3.94 A stretched out,
    above the factory Current Limit: the loop raised it to 6000 mA). The arm sags while the axes
    switch to Current mode (torque off for the mode change, the current loop's first ticks:
    measured 2.6 mrad at the shoulder), then holds: over the next 9 s of the 10 it moves less
    than 1e-5 rad (measured 0: static friction holds what gravity compensation leaves)."""
    board, transport, dev = arm
    loop = WireLoop(dev, ImpedanceController.for_robot(DESC, Gains.teach()), rate_hz=100.0)
    assert [d.current_limit_ma for d in loop.controller.drives] == [3000, 6000, 5000]
    loop.start(DRIVES)
    assert dev.client.read_item(2, ct.CURRENT_LIMIT) == 6000
    assert dev.client.read_item(2, ct.OPERATING_MODE) == 0
    run = loop.run(_hold_here(loop), 10.0)
    assert run.stopped == "done" and len(run.t_s) == pytest.approx(1000, abs=2)
    sag = np.abs(run.q[run.t_s >= 1.0][0] - run.q[0])
    drift = np.max(np.abs(run.q[run.t_s >= 1.0] - run.q[run.t_s >= 1.0][0]), axis=0)
    print(f"sag in the first second {sag} rad, drift over the next 9 s {drift} rad")
    assert sag.max() < 0.01 and drift.max() < 1e-5
    assert run.current_ma[-1][1] == pytest.approx(3940, abs=20)
    loop.hold()
    assert dev.client.read_item(2, ct.OPERATING_MODE) == 3


def test_the_watchdog_takes_the_torque_off_when_the_loop_stops(arm):
    """The loop runs 0.5 s and stops without a word (the host died): 0.1 s later the bus
    watchdog has set every Goal Current to 0 and the motors carry no current on average over
    the next 0.5 s (the current loop holds 0 A; against the falling shaft's rising back-EMF its
    every-tick current ripples, peaks of ~0.2 A measured, so one instant's sample says nothing
    of the torque); the arm, no longer carried, falls."""
    board, transport, dev = arm
    loop = WireLoop(dev, ImpedanceController.for_robot(DESC, Gains.teach()), rate_hz=200.0,
                    watchdog_s=0.1)
    loop.start(DRIVES)
    run = loop.run(_hold_here(loop), 0.5)
    assert run.current_ma[-1][1] > 3000
    q_stop = np.array(board.arm_joints()[0])
    transport.sleep(0.15)  # silence
    goals = [dev.client.read_item(i, ct.GOAL_CURRENT) for i in (1, 2, 3)]
    present = []
    for _ in range(500):  # every control tick of the next 0.5 s
        transport.sleep(board.tick_s)
        present.append([board.axis_state(k).current_A for k in range(3)])
    mean_a = np.mean(present, axis=0)
    fell = np.array(board.arm_joints()[0]) - q_stop
    print(f"after the watchdog: Goal Current {goals} mA, mean motor currents {mean_a} A, the "
          f"arm moved {fell} rad in 0.5 s")
    assert goals == [0, 0, 0]
    assert np.max(np.abs(mean_a)) < 0.05
    assert fell[1] < -0.05  # the shoulder drops


def test_a_loop_silent_past_the_watchdog_stops_and_says_so(arm):
    """A period that overruns the watchdog (here the host sleeps 0.3 s in one) ends the run as
    stalled: LoopStalled names how long it was silent."""
    board, transport, dev = arm
    loop = WireLoop(dev, ImpedanceController.for_robot(DESC, Gains.teach()), rate_hz=200.0,
                    watchdog_s=0.1)
    loop.start(DRIVES)
    stalls = iter([0.3])

    def slow(t, q, out):
        if t > 0.2:
            transport.sleep(next(stalls, 0.0))

    run = loop.run(_hold_here(loop), 1.0, on_period=slow)
    assert run.stopped == "stalled"
    with pytest.raises(LoopStalled, match=r"silent for 30\d ms .* longer than the bus watchdog"):
        run.raise_for_stop()


def test_a_loop_rate_out_of_range_is_refused(arm):
    from host.errors import UsageError

    _, _, dev = arm
    with pytest.raises(UsageError, match=r"loop rate must be in \(0, 2000\] Hz"):
        WireLoop(dev, ImpedanceController.for_robot(DESC, Gains.teach()), rate_hz=5000.0)


def test_impedance_cli_moves_the_emulated_arm(emulator_factory, capsys):
    """`hilbridge impedance` on `hilbridge emulate --robot seed3dof`, in realtime at 500 Hz:
    from where the arm is to (1.2, 0.4, 0.9) m in 1 s, held 1 s; with the default (seed 001's
    Bees) gains the end effector ends within 5 cm, the loop's figures reported. An unreachable
    point is refused before anything moves (exit 1), a negative gain is the command line's
    fault (exit 2)."""
    emu = emulator_factory("--robot", "seed3dof")
    rc = main(["impedance", "--port", emu.port, "1.2", "0.4", "0.9", "--duration", "1.5",
               "--settle", "2", "--reply-timeout", "0.25", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    res = json.loads(out.out)
    print({k: res[k] for k in ("final_error_m", "peak_error_m", "achieved_rate_hz",
                               "period_p99_s", "late")})
    assert res["final_error_m"] < 0.05
    assert res["current_limits_ma"] == [3000, 6000, 5000]
    # the rate itself is a benchmark figure (bench_impedance): a loaded machine reaches ~110 Hz
    assert res["periods"] > 100 and res["stopped"] == "done"
    assert main(["impedance", "--port", emu.port, "2.5", "0", "0.2625"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "0.5 m outside the workspace" in err
    with pytest.raises(SystemExit) as exc:
        main(["impedance", "--port", emu.port, "--k", "-1", "1", "0", "1"])
    assert exc.value.code == 2
