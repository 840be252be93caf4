"""`hilbridge move` and `hilbridge path`: the end effector to Cartesian points, through the device.

    hilbridge move --port P X Y Z [--profile quintic] [--duration 2] [--branch front-up]
                   [--rate 50] [--robot seed3dof] [--line] [--json]
    hilbridge path --port P FILE [--out path.png] [--profile quintic] [--rate 50] [--json]

move solves the IK of (X, Y, Z) (m, base frame; host/arm/ik.py: closed form for the seed 3-DOF arm,
Levenberg-Marquardt otherwise), takes the solution of --branch or the one nearest the arm's
present joints, and streams Goal Positions (one SYNC_WRITE per sample) at --rate along the profile
(host/arm/trajectory.py: step, sinusoidal, sigmoid as seed 001 eq. 16-19, quintic, trapezoidal), in
joint space or, with --line, along the straight Cartesian line. It then waits for the joints to
settle and prints the final Cartesian error (FK of the reached joints vs the target) and the peak
tracking error (FK of the present joints vs FK of the goal just sent, over the stream); --json:
{"target_m", "q_goal_rad", "reached_m", "final_error_m", "peak_tracking_error_m", ...}.

move and path keep within the joints' Velocity Limit (44), read from the device: a plan that
needs more is stretched in time, and a line on stderr says by how much (host/arm/motion.py; a
`step` profile is left a step: the firmware makes it a move at Velocity Limit).

path runs a point sequence through the same stream: a CSV with a header t,x,y,z (s, m) or a TOML
file of [[point]] tables {t = 1.0, xyz = [x, y, z]}, as the seeds' point tables. The arm starts
from where it is at t = 0 (a first point at t = 0 is reached after --lead-in seconds), moves along
the profile between consecutive points in Cartesian space, and the plot of commanded vs actual
end-effector path goes to --out.

Only the wire is used (host.connect, host.arm.motion); --robot names the description the device
was started with (`hilbridge emulate --robot seed3dof`). Errors are one line on stderr: exit
status 1 for a refused move (no device, an unreachable point with its distance, a bad points
file or robot description), 2 for a bad command line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from host.arm.ik import BRANCHES, Articulated3R, solve_position
from host.arm.motion import (
    StreamResult,
    cartesian_samples,
    choose_solution,
    limit_stretch,
    present_q,
    run_path,
    stream,
    velocity_limits,
)
from host.arm.points import read_points
from host.arm.trajectory import PROFILES, joint_move
from host.cli.command import Command
from host.cli.options import add_link_options, finite, non_negative, positive, reply_timeout_s
from host.errors import HilbridgeError, PortNotFound, RobotDescriptionError, UsageError

DEFAULT_ROBOT = "seed3dof"
DEFAULT_TOL_COUNTS = 20
BRANCH_NAMES = tuple(f"{s}-{e}" for s, e in BRANCHES)


def _load(robot: str):
    """The arm and joint units of --robot, from one reading of its description."""
    from host.robot import load_robot

    try:
        desc = load_robot(robot)
        chain = desc.arm()
    except RobotDescriptionError as exc:
        raise RobotDescriptionError(f"--robot {robot}: {exc}") from None
    if len(desc.joints) != chain.n:
        raise RobotDescriptionError(
            f"--robot {robot}: {chain.n} arm joints but {len(desc.joints)} drives")
    return chain, desc


def _connect(args, desc):
    from host.connect import connect

    if not args.port:
        raise PortNotFound("no port: give --port or set HILBRIDGE_PORT")
    dev = connect(args.port, face="dynamixel", robot=desc, timeout_s=reply_timeout_s(args),
                  baudrate=args.baud)
    missing = [j.id for j in desc.joints if j.id not in dev.axes]
    if missing:
        dev.close()
        raise HilbridgeError(f"{args.port}: no axis answers for joint ID(s) {missing} of "
                             f"{desc.name} (found IDs {sorted(dev.axes)})")
    return dev


def _summary(chain, target, res: StreamResult, duration_s: float) -> dict:
    reached = chain.position(res.q_final)
    return {
        "target_m": [float(v) for v in target],
        "q_goal_rad": [float(v) for v in res.q_cmd[-1]],
        "reached_m": [float(v) for v in reached],
        "q_reached_rad": [float(v) for v in res.q_final],
        "final_error_m": float(np.linalg.norm(reached - target)),
        "peak_tracking_error_m": float(np.max(res.tracking_errors_m(chain))),
        "samples": len(res.t),
        "duration_s": duration_s,
    }


def _text(summary: dict) -> str:
    xyz = ", ".join(f"{v:.4f}" for v in summary["reached_m"])
    return (f"reached ({xyz}) m: final error {summary['final_error_m'] * 1e3:.3f} mm, peak "
            f"tracking error {summary['peak_tracking_error_m'] * 1e3:.2f} mm over "
            f"{summary['samples']} goals in {summary['duration_s']:g} s")


def _common(p: argparse.ArgumentParser) -> None:
    add_link_options(p)
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help=f"robot description the device serves (default {DEFAULT_ROBOT})")
    p.add_argument("--profile", choices=PROFILES, default="quintic",
                   help="shape of each segment (default quintic)")
    p.add_argument("--rate", type=positive(float, at_least=0.1, at_most=1000), default=50.0,
                   metavar="HZ", help="goal streaming rate, 0.1..1000 (default 50)")
    p.add_argument("--tol", type=non_negative(float), default=DEFAULT_TOL_COUNTS, metavar="COUNTS",
                   help=f"settled when every joint is this close to its goal (default "
                        f"{DEFAULT_TOL_COUNTS})")
    p.add_argument("--timeout", type=positive(float), default=10.0, metavar="S",
                   help="give up settling after S seconds (default 10)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


class Move(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        for axis in ("x", "y", "z"):
            p.add_argument(axis, type=finite, metavar=axis.upper(), help=f"{axis}, m (base frame)")
        _common(p)
        p.add_argument("--duration", type=positive(float, at_most=3600), default=2.0, metavar="S",
                       help="duration of the move (default 2)")
        p.add_argument("--branch", choices=BRANCH_NAMES,
                       help="IK branch (seed 3-DOF arm); default: the one nearest the present "
                            "joints")
        p.add_argument("--line", action="store_true",
                       help="along the straight Cartesian line instead of in joint space")

    def run(self, args) -> int:
        chain, desc = _load(args.robot)
        target = np.array([args.x, args.y, args.z])
        if args.branch is not None:
            try:
                Articulated3R.from_chain(chain)
            except ValueError:
                raise UsageError(
                    f"--branch applies to the seed 3-DOF arm form, not {chain.name}"
                ) from None
        solve_position(chain, target, all_solutions=True)  # unreachable: say so first
        with _connect(args, desc) as dev:
            q_now = present_q(dev, desc)
            q_goal = choose_solution(chain, target, q_now, args.branch)
            duration = args.duration
            t, q_samples = self._plan(chain, q_now, q_goal, target, duration, args)
            factor, who = limit_stretch(desc, t, q_samples, velocity_limits(dev, desc))
            if factor > 1.0 and args.profile != "step":
                duration = math.ceil(duration * factor * args.rate) / args.rate  # whole samples
                t, q_samples = self._plan(chain, q_now, q_goal, target, duration, args)
                print(f"hilbridge move: {args.duration:g} s stretched to {duration:.2f} s: {who}",
                      file=sys.stderr)
            res = stream(dev, desc, t, q_samples, args.tol, args.timeout)
        summary = _summary(chain, target, res, duration)
        print(json.dumps(summary) if args.json else _text(summary))
        return 0

    @staticmethod
    def _plan(chain, q_now, q_goal, target, duration_s: float, args):
        """Times and joint samples of the move over duration_s: along the line (--line) or in
        joint space."""
        if not args.line:
            traj = joint_move(args.profile, q_now, q_goal, duration_s, args.rate)
            return traj.t, traj.values
        try:
            line, q_samples = cartesian_samples(chain, q_now, [0.0, duration_s],
                                                [chain.position(q_now), target], args.profile,
                                                args.rate)
        except ValueError as exc:  # a sample the arm cannot reach
            raise HilbridgeError(f"--line: {exc}") from None
        return line.t, q_samples


class FollowPath(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("file", metavar="FILE", help="points: CSV (t,x,y,z) or TOML ([[point]])")
        _common(p)
        p.add_argument("--out", default="path.png", metavar="PNG",
                       help="plot of commanded vs actual path (default path.png)")
        p.add_argument("--lead-in", type=positive(float, at_most=3600), default=2.0, metavar="S",
                       help="time to reach a first point given at t = 0 (default 2)")

    def run(self, args) -> int:
        from host.arm.plots import plot_path

        chain, desc = _load(args.robot)
        times, points = read_points(Path(args.file))
        for p in points:
            solve_position(chain, p)  # an unreachable point: its distance, before connecting
        with _connect(args, desc) as dev:
            res, duration = run_path(dev, chain, desc, times, points, profile=args.profile,
                                     rate_hz=args.rate, lead_in_s=args.lead_in,
                                     tol_counts=args.tol, timeout_s=args.timeout,
                                     log=lambda line: print(f"hilbridge path: {line}",
                                                            file=sys.stderr))
        out = Path(args.out)
        plot_path(out, chain, res, points, f"hilbridge path {Path(args.file).name}: "
                                           f"{chain.name}, {args.profile}")
        summary = _summary(chain, points[-1], res, duration) | {"plot": str(out)}
        print(json.dumps(summary) if args.json else f"{_text(summary)}; wrote {out}")
        return 0
