"""`hilbridge demo`: move the arm's end effector through a few Cartesian points and report how it
went.

Each point is reached along a straight Cartesian line (quintic profile, seed 001/002), streamed as
joint goals (SYNC_WRITE at STREAM_HZ) from the IK of every sample, then the joints settle
(host.arm.motion.through_points). Printed: the joints' commanded vs reached angles per point, then
each point's Cartesian error; written: samples.csv (every joint at every streamed goal),
positions.png (joints vs time) and path.png (commanded vs actual end-effector path).

Only the wire is used: with no --port an embedded emulator serving the robot description (default
seed3dof: the motors coupled to the arm's rigid-body dynamics, sim_device/csrc/arm.h) is started as
a realtime pty server (host.cli.emulators.embedded_emulator, the CLI's embedded default) and the
demo talks to it through its pty exactly as to a real board.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import sys
from pathlib import Path

import numpy as np

from host.arm.motion import SAMPLE_FIELDS, PointReached, Reached, through_points
from host.cli.axes import add_port_options
from host.cli.command import Command
from host.cli.options import link_kwargs
from host.connect import connect
from host.errors import RobotDescriptionError
from host.robot import load_robot

DEMO_ROBOT = "seed3dof"
# End-effector points (m, base frame), inside the seed arm's reach and joint limits; every joint
# turns between consecutive ones.
POINTS_M = ((1.2, 0.4, 0.9), (0.9, -0.5, 1.3), (1.4, 0.1, 0.5))
SEGMENT_S = 1.2
STREAM_HZ = 50.0
TOL_COUNTS = 20
STEP_TIMEOUT_S = 10.0
CSV_FIELDS = SAMPLE_FIELDS


def _write_csv(path: Path, samples: list[tuple]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for row in samples:
            w.writerow([f"{row[0]:.6f}", *row[1:6], f"{row[6]:.6f}", f"{row[7]:.6f}"])


def table(reached: list[Reached]) -> str:
    lines = [
        f"{'step':>4} {'joint':<9} {'ID':>2} {'commanded rad':>13} {'reached rad':>12} "
        f"{'error rad':>10} {'error counts':>12}"
    ]
    for r in reached:
        lines.append(
            f"{r.step:>4} {r.joint:<9} {r.id:>2} {r.goal_rad:>13.4f} {r.position_rad:>12.4f} "
            f"{r.error_rad:>10.5f} {r.error_counts:>12d}"
        )
    return "\n".join(lines)


def point_table(results: list[PointReached]) -> str:
    lines = [f"{'step':>4} {'target m':>24} {'reached m':>24} {'error mm':>9} {'peak mm':>8}"]
    for r in results:
        target = " ".join(f"{v:7.4f}" for v in r.target_m)
        got = " ".join(f"{v:7.4f}" for v in r.reached_m)
        lines.append(f"{r.step:>4} {target:>24} {got:>24} {r.error_m * 1e3:>9.3f} "
                     f"{r.peak_tracking_error_m * 1e3:>8.2f}")
    return "\n".join(lines)


class Demo(Command):
    description = (
        "With no --port: start an embedded emulator of the robot (default seed3dof, its "
        "motors coupled to the arm's dynamics) on a pty, enable torque, move the end effector "
        "through a few Cartesian points (IK, straight lines streamed as SYNC_WRITE goals), "
        "print commanded vs reached joints and points, and write plots (PNG) and the samples "
        "(CSV) to DIR."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--out", default="hilbridge-demo", metavar="DIR",
                       help="output directory (default ./hilbridge-demo/)")

    def run(self, args) -> int:
        from host.arm.plots import plot_joints, plot_path
        from host.cli.emulators import embedded_emulator

        out_dir = Path(args.out)
        robot = load_robot(args.robot or DEMO_ROBOT)
        chain = robot.description.arm
        if chain is None:
            raise RobotDescriptionError(
                f"robot {robot.name} has no arm (no dh rows): the demo moves an arm")
        with contextlib.ExitStack() as stack:
            port = args.port
            if not port:
                port = stack.enter_context(embedded_emulator(robot))
                print(f"embedded emulator ({robot.name}) on {port}", file=sys.stderr)
            dev = stack.enter_context(
                connect(port, face="dynamixel", robot=robot, baudrate=args.baud,
                        **link_kwargs(args))
            )
            out_dir.mkdir(parents=True, exist_ok=True)
            tour = through_points(dev, chain, POINTS_M, segment_s=SEGMENT_S, rate_hz=STREAM_HZ,
                                  tol_counts=TOL_COUNTS, timeout_s=STEP_TIMEOUT_S,
                                  log=lambda line: print(line, file=sys.stderr))
        _write_csv(out_dir / "samples.csv", tour.samples)
        plot_joints(out_dir / "positions.png", tour.samples, [j.id for j in robot.joints],
                    "hilbridge demo: joint position vs time")
        plot_path(out_dir / "path.png", chain, tour.stream, np.array(POINTS_M),
                  f"hilbridge demo: {chain.name} through {len(POINTS_M)} points")
        print(table(tour.reached))
        print()
        print(point_table(tour.points))
        print(f"wrote {out_dir / 'path.png'}, {out_dir / 'positions.png'} and "
              f"{out_dir / 'samples.csv'}", file=sys.stderr)
        return 0
