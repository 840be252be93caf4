"""Send joint goals and wait until the arm holds them -- the user's script under test.

    python -m mybot.goals --port /dev/ttyUSB0 1:2000 2:-1000
"""

from __future__ import annotations

import argparse
import sys

import host


def move_to(port: str, goals: dict[int, int], tol_counts: int = 20, timeout_s: float = 3.0):
    """Enable the axes, send the goals (counts) in one SYNC_WRITE, wait until they are held;
    returns the states read at the end."""
    with host.connect(port) as dev:
        dev.enable(goals)
        dev.sync_goals(goals)
        return dev.wait_reached(tol=tol_counts, timeout=timeout_s)


def _goal(text: str) -> tuple[int, int]:
    axis, _, counts = text.partition(":")
    return int(axis), int(counts)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="mybot.goals", description=__doc__)
    p.add_argument("--port", required=True)
    p.add_argument("goals", nargs="+", type=_goal, metavar="ID:COUNTS")
    args = p.parse_args(argv)
    states = move_to(args.port, dict(args.goals))
    for dxl_id, state in states.items():
        print(f"ID {dxl_id}: {state.position} counts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
