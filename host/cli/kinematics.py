"""`hilbridge fk` and `hilbridge ik`: offline kinematics from a robot description (no device).

    hilbridge fk --robot R Q1 Q2 ... [--json]     -> x y z      | {"xyz": [x, y, z]}
    hilbridge ik --robot R X Y Z [--all] [--json] -> q1 q2 ...  | {"solutions": [[q1, ...], ...]}

Angles in rad, positions in m, in the robot's base frame. R is a built-in name (seed3dof,
faraman-ac2, faraman-at2) or a TOML file. The seed 3-DOF arm is solved in closed form (every branch
with --all, else the first valid of front/up, front/down, back/up, back/down); other arms by
Levenberg-Marquardt on the position (--all: the distinct solutions from 32 random starts).
"""

from __future__ import annotations

import argparse

import numpy as np

from host.arm.ik import solve_position
from host.cli.command import Command, json_text
from host.cli.options import finite
from host.errors import UsageError
from host.robot import load_arm
from motor_models.robot import builtin_robots


def _robot_help() -> str:
    return f"built-in name ({', '.join(builtin_robots())}) or a robot description TOML file"


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


class Fk(Command):
    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--robot", required=True, help=_robot_help())
        p.add_argument("q", nargs="+", type=finite, metavar="Q", help="joint angles, rad")
        p.add_argument("--json", action="store_true", help='print {"xyz": [x, y, z]}')

    def run(self, args) -> int:
        chain = load_arm(args.robot)
        if len(args.q) != chain.n:
            raise UsageError(f"{chain.name} has {chain.n} joints; got {len(args.q)} angle(s)")
        xyz = chain.position(np.array(args.q))
        print(json_text({"xyz": [float(v) for v in xyz]}) if args.json else _fmt(xyz))
        return 0


class Ik(Command):
    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--robot", required=True, help=_robot_help())
        for axis in ("x", "y", "z"):
            p.add_argument(axis, type=finite, metavar=axis.upper(), help=f"{axis}, m")
        p.add_argument("--all", action="store_true", help="every solution, not only the first")
        p.add_argument("--json", action="store_true",
                       help='print {"solutions": [[q1, ...], ...]}')

    def run(self, args) -> int:
        chain = load_arm(args.robot)
        sols = solve_position(chain, [args.x, args.y, args.z], all_solutions=args.all)
        if args.json:
            print(json_text({"solutions": [[float(v) for v in q] for q in sols]}))
        else:
            for q in sols:
                print(_fmt(q))
        return 0
