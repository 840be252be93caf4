"""The byte loss `hilbridge demo`'s goal sequence survives, with and without the host's retries
(issue 13, docs/faults.md "The host keeps its word").

The demo's tour (host.cli.demo: seed3dof, its three Cartesian points, each a straight line
streamed at 50 Hz, then a wait within 20 counts) on the lockstep board (host.cli.emulators.
lockstep_robot: the arm's dynamics, the UART paced at 1 Mbit/s, a 10 ms reply timeout of board
time) with `loss=P` -- each byte lost with probability P, both ways -- from power-on, connect
included. A run completes when the tour ends with every point reached; it fails when the host
gives up on an axis (AxisFailed, NoResponse, ...: one line naming it). Every rate is run with
SEEDS fault seeds; the figure is the highest rate of LOSS_RATES at which every seed completed,
for each retries setting, all in the same run. Board time, deterministic: the same figures on
any machine.
"""

from __future__ import annotations

LOSS_RATES = (0.0, 0.001, 0.003, 0.01, 0.03, 0.1)
RETRIES = (0, 3, 10)  # never, the client's default, many
SEEDS = 5


def _tour_completes(loss: float, retries: int, seed: int) -> bool:
    from host.arm.motion import through_points
    from host.cli import demo
    from host.cli.emulators import lockstep_robot
    from host.errors import HilbridgeError
    from host.robot import load_robot

    robot = load_robot(demo.DEMO_ROBOT)
    faults = [f"loss={loss}"] if loss else []
    try:
        with lockstep_robot(robot, faults, fault_seed=seed, retries=retries) as dev:
            through_points(dev, robot.description.arm, demo.POINTS_M, segment_s=demo.SEGMENT_S,
                           rate_hz=demo.STREAM_HZ, tol_counts=demo.TOL_COUNTS,
                           timeout_s=demo.STEP_TIMEOUT_S)
    except HilbridgeError:
        return False
    return True


def run():
    out = []
    for retries in RETRIES:
        best = None
        for loss in LOSS_RATES:
            done = sum(_tour_completes(loss, retries, seed) for seed in range(SEEDS))
            out.append((f"demo_tour_completed_loss_{loss * 100:g}pct_retries_{retries}", done,
                        f"of {SEEDS} seeds"))
            if done == SEEDS and (best is None or loss > best):
                best = loss
        out.append((f"demo_tour_max_byte_loss_retries_{retries}",
                    -1.0 if best is None else best * 100, "%"))
    return out
