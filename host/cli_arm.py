"""`hilbridge fk` and `hilbridge ik`: offline kinematics from a robot description (no device).

    hilbridge fk --robot R Q1 Q2 ... [--json]     -> x y z      | {"xyz": [x, y, z]}
    hilbridge ik --robot R X Y Z [--all] [--json] -> q1 q2 ...  | {"solutions": [[q1, ...], ...]}

Angles in rad, positions in m, in the robot's base frame. R is a built-in name (seed3dof,
faraman-ac2, faraman-at2) or a TOML file. The seed 3-DOF arm is solved in closed form (every branch
with --all, else the first valid of front/up, front/down, back/up, back/down); other arms by
Levenberg-Marquardt on the position (--all: the distinct solutions from 32 random starts).
Errors are one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from host.cli_args import finite
from host.errors import HilbridgeError
from host.ik import solve_position
from motor_models.robot import builtin_robots, load_arm


def _robot_help() -> str:
    return f"built-in name ({', '.join(builtin_robots())}) or a robot description TOML file"


def _fail(args: argparse.Namespace, message: str) -> int:
    print(f"hilbridge {args.command}: error: {message}", file=sys.stderr)
    return 2


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def run_fk(args: argparse.Namespace) -> int:
    try:
        chain = load_arm(args.robot)
        if len(args.q) != chain.n:
            return _fail(args, f"{chain.name} has {chain.n} joints; got {len(args.q)} angle(s)")
        xyz = chain.position(np.array(args.q))
    except (HilbridgeError, ValueError, OSError) as exc:
        return _fail(args, str(exc))
    print(json.dumps({"xyz": [float(v) for v in xyz]}) if args.json else _fmt(xyz))
    return 0


def run_ik(args: argparse.Namespace) -> int:
    try:
        chain = load_arm(args.robot)
        sols = solve_position(chain, [args.x, args.y, args.z], all_solutions=args.all)
    except (HilbridgeError, ValueError, OSError) as exc:
        return _fail(args, str(exc))
    if args.json:
        print(json.dumps({"solutions": [[float(v) for v in q] for q in sols]}))
    else:
        for q in sols:
            print(_fmt(q))
    return 0


def add_parsers(sub) -> None:
    """Register `fk` and `ik` on an argparse sub-parsers object."""
    fk = sub.add_parser("fk", help="forward kinematics: joint angles (rad) -> end-effector xyz (m)")
    fk.add_argument("--robot", required=True, help=_robot_help())
    fk.add_argument("q", nargs="+", type=finite, metavar="Q", help="joint angles, rad")
    fk.add_argument("--json", action="store_true", help='print {"xyz": [x, y, z]}')
    fk.set_defaults(run=run_fk)

    ik = sub.add_parser("ik", help="inverse kinematics: end-effector xyz (m) -> joint angles (rad)")
    ik.add_argument("--robot", required=True, help=_robot_help())
    for axis in ("x", "y", "z"):
        ik.add_argument(axis, type=finite, metavar=axis.upper(), help=f"{axis}, m")
    ik.add_argument("--all", action="store_true", help="every solution, not only the first")
    ik.add_argument("--json", action="store_true", help='print {"solutions": [[q1, ...], ...]}')
    ik.set_defaults(run=run_ik)
