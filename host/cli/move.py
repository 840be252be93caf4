"""`hilbridge move` and `hilbridge path`: the end effector to Cartesian points, through the device.

    hilbridge move --port P X Y Z [--profile quintic] [--duration 2] [--branch front-up]
                   [--rate 50] [--robot seed3dof] [--line] [--json]
    hilbridge move --port P X Y Z --avoid OBSTACLES.toml [--link-radius 0.05] [--clearance 0.1]
                   [--vel-limit 0.8 | --duration S] ...
    hilbridge path --port P FILE [--out path.png] [--profile quintic] [--rate 50] [--json]

move solves the IK of (X, Y, Z) (m, base frame; host/arm/ik.py: closed form for the seed 3-DOF arm,
Levenberg-Marquardt otherwise), takes the solution of --branch or the one nearest the arm's
present joints, and streams Goal Positions (one SYNC_WRITE per sample) at --rate along the profile
(host/arm/trajectory.py: step, sinusoidal, sigmoid as seed 001 eq. 16-19, quintic, trapezoidal), in
joint space or, with --line, along the straight Cartesian line. It then waits for the joints to
settle and prints the final Cartesian error (FK of the reached joints vs the target) and the peak
tracking error (FK of the present joints vs FK of the goal just sent, over the stream); --json:
{"target_m", "q_goal_rad", "reached_m", "final_error_m", "peak_tracking_error_m", ...}.

With --avoid FILE (spheres and boxes, TOML: docs/planning.md) the move goes round the obstacles: a
joint-space path from the present joints to a collision-free IK solution (of --branch, if given),
planned by RRT-Connect (host.arm.planning.plan_arm) with the links as capsules of --link-radius m
kept --clearance m from every obstacle (the margin the tracking error may eat), walked at
--vel-limit rad/s per joint (or in --duration s) along the profile. The figures add the plan
(planner, waypoints, planned clearance) and the smallest clearance of the joints the device
reported along the stream (measured_min_clearance_m); a reported pose in an obstacle is exit 1.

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
from host.cli.command import Command, json_text
from host.cli.options import add_link_options, finite, link_kwargs, non_negative, positive
from host.errors import HilbridgeError, PortNotFound, RobotDescriptionError, UsageError

DEFAULT_ROBOT = "seed3dof"
DEFAULT_TOL_COUNTS = 20
DEFAULT_DURATION_S = 2.0
# --avoid: the capsules' radius, the margin for the tracking error and the joint speed along the
# path (tests/test_planning_emulator.py: the seed arm at 0.8 rad/s keeps 0.155 m of a planned
# 0.1 m + 0.05 m link radius)
AVOID_OPTIONS = {"--link-radius": 0.05, "--clearance": 0.1, "--vel-limit": 0.8}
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
    dev = connect(args.port, face="dynamixel", robot=desc, baudrate=args.baud,
                  **link_kwargs(args))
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


def _avoid_summary(arm_plan, res: StreamResult, obstacles: str) -> dict:
    """--avoid's figures: the plan, and the clearance of the joints the device reported."""
    reported = np.vstack([res.q_meas, res.q_final[None]])
    return {
        "obstacles": obstacles,
        "planner": arm_plan.result.planner,
        "waypoints": len(arm_plan.path),
        "path_rad": arm_plan.path.tolist(),
        "planned_min_clearance_m": arm_plan.min_clearance_m(),
        "measured_min_clearance_m": float(arm_plan.space.clearance(reported).min()),
        "q_reported_rad": reported.tolist(),  # after each goal, then settled
        "link_radius_m": arm_plan.space.link_radius_m,
        "clearance_m": arm_plan.space.clearance_m,
    }


def _text(summary: dict) -> str:
    xyz = ", ".join(f"{v:.4f}" for v in summary["reached_m"])
    text = (f"reached ({xyz}) m: final error {summary['final_error_m'] * 1e3:.3f} mm, peak "
            f"tracking error {summary['peak_tracking_error_m'] * 1e3:.2f} mm over "
            f"{summary['samples']} goals in {summary['duration_s']:g} s")
    if "obstacles" in summary:
        text += (f"; round {summary['obstacles']} by {summary['waypoints']} waypoints, links "
                 f"{summary['measured_min_clearance_m'] * 1e3:.0f} mm clear as reported "
                 f"(planned {summary['planned_min_clearance_m'] * 1e3:.0f} mm)")
    return text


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
        p.add_argument("--duration", type=positive(float, at_most=3600), metavar="S",
                       help=f"duration of the move (default {DEFAULT_DURATION_S:g}; with --avoid: "
                            "from --vel-limit)")
        p.add_argument("--branch", choices=BRANCH_NAMES,
                       help="IK branch (seed 3-DOF arm); default: the one nearest the present "
                            "joints")
        p.add_argument("--line", action="store_true",
                       help="along the straight Cartesian line instead of in joint space")
        avoid = p.add_argument_group("going round obstacles")
        avoid.add_argument("--avoid", metavar="FILE",
                           help="plan a joint path round the spheres and boxes of FILE (TOML)")
        avoid.add_argument("--link-radius", type=non_negative(float), metavar="M",
                           help="with --avoid: the links' capsule radius (default "
                                f"{AVOID_OPTIONS['--link-radius']:g})")
        avoid.add_argument("--clearance", type=non_negative(float), metavar="M",
                           help="with --avoid: kept between links and obstacles in the plan "
                                f"(default {AVOID_OPTIONS['--clearance']:g})")
        avoid.add_argument("--vel-limit", type=positive(float, at_most=100), metavar="RAD_S",
                           help="with --avoid: joint speed along the path (default "
                                f"{AVOID_OPTIONS['--vel-limit']:g}; --duration overrides)")

    @staticmethod
    def _check_avoid(args) -> None:
        given = [o for o in AVOID_OPTIONS if getattr(args, o[2:].replace("-", "_")) is not None]
        if not args.avoid:
            if given:
                raise UsageError(f"{', '.join(given)} apply to --avoid FILE")
            return
        if args.line:
            raise UsageError("--avoid plans in joint space; --line moves along the straight line")
        if args.profile == "step":
            raise UsageError("--avoid needs a continuous profile: 'step' jumps to the goal, off "
                             "the planned path")
        if args.vel_limit is not None and args.duration is not None:
            raise UsageError("--vel-limit and --duration both set the pace; give one")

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
        self._check_avoid(args)
        solve_position(chain, target, all_solutions=True)  # unreachable: say so first
        duration = DEFAULT_DURATION_S if args.duration is None else args.duration
        arm_plan = None
        with _connect(args, desc) as dev:
            q_now = present_q(dev, desc)
            q_goal = choose_solution(chain, target, q_now, args.branch)
            if args.avoid:
                arm_plan, traj = self._avoiding(chain, q_now, target, q_goal, args)
                t, q_samples, duration = traj.t, traj.values, float(traj.t[-1])
            else:
                t, q_samples = self._plan(chain, q_now, q_goal, target, duration, args)
            factor, who = limit_stretch(desc, t, q_samples, velocity_limits(dev, desc))
            if factor > 1.0 and args.profile != "step":  # (a step stays one: the firmware's)
                stretched = math.ceil(duration * factor * args.rate) / args.rate  # whole samples
                if args.avoid:
                    from host.arm.planning import joint_trajectory

                    traj = joint_trajectory(arm_plan.path, args.rate, args.profile,
                                            duration_s=stretched)
                    t, q_samples = traj.t, traj.values
                else:
                    t, q_samples = self._plan(chain, q_now, q_goal, target, stretched, args)
                print(f"hilbridge move: {duration:g} s stretched to {stretched:.2f} s: {who}",
                      file=sys.stderr)
                duration = stretched
            res = stream(dev, desc, t, q_samples, args.tol, args.timeout)
        summary = _summary(chain, target, res, duration)
        if arm_plan is not None:
            summary |= _avoid_summary(arm_plan, res, args.avoid)
        print(json_text(summary) if args.json else _text(summary))
        if arm_plan is not None and summary["measured_min_clearance_m"] < 0:
            raise HilbridgeError(
                f"the joints the device reported put a link "
                f"{-summary['measured_min_clearance_m'] * 1e3:.1f} mm inside an obstacle of "
                f"{args.avoid}: raise --clearance or lower --vel-limit")
        return 0

    @staticmethod
    def _avoiding(chain, q_now, target, q_goal, args):
        """The plan round --avoid's obstacles from the present joints (to q_goal with --branch,
        else to any collision-free IK solution of target), and its timed samples."""
        from host.arm.planning import joint_trajectory, plan_arm

        def opt(name):
            value = getattr(args, name[2:].replace("-", "_"))
            return AVOID_OPTIONS[name] if value is None else value

        arm_plan = plan_arm(chain, args.avoid, None if args.branch else target,
                            q_goal=q_goal if args.branch else None, q_start=q_now,
                            link_radius_m=opt("--link-radius"), clearance_m=opt("--clearance"))
        traj = joint_trajectory(arm_plan.path, args.rate, args.profile,
                                duration_s=args.duration, vel_limit_rad_s=opt("--vel-limit"))
        return arm_plan, traj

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
        print(json_text(summary) if args.json else f"{_text(summary)}; wrote {out}")
        return 0
