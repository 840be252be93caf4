"""`hilbridge replay`: send a recorded session again and compare the answers with the recorded ones.

    $ hilbridge replay golden.jsonl --port /dev/pts/7
    replayed 14 packets, compared 33 replies: no difference
    $ hilbridge replay golden.jsonl --emulate --axes 3 --position-tol 5
    replayed 14 packets, compared 33 replies: 2 differences
    packet 6 (trace line 13, t=0.141 s): SYNC_READ broadcast IDs 1,2,3: present_position
      ID 1 present_position 2726, recorded 3049 (tolerance 5 count)

TRACE is a recording (`hilbridge proxy`, `hilbridge sniff --trace`, `hilbridge emulate --trace`).
Its host -> device packets are sent at their recorded intervals to --port (the emulator or a
board, paced by the wall clock) or, with --emulate, to a fresh lockstep emulator (exact: the
intervals are virtual time, so the run is repeatable and takes no wall time); each answer is
compared with the recorded one: ID, error field, items by name within their tolerance, and reply
time within --timing-tol. Positions, velocities, PWM and currents get the tolerances below; any
other item must match exactly unless --tol ITEM=VALUE says otherwise (inf: not compared);
Realtime Tick (from power-on) and Moving (the velocity against its threshold: the velocity is
compared instead) are compared only when given one. Replay a trace against a device in the state it
was recorded from (freshly started). Exit status 0: no difference; 1: a difference (listed).
"""

from __future__ import annotations

import argparse

from host.cli.command import Command
from host.cli.options import DEFAULT_BAUD, non_negative, positive
from host.cli.proxy import one_line_errors
from host.errors import HilbridgeError, UsageError
from host.wire.replay import Tolerances

PROG = "hilbridge replay"
_DEFAULTS = Tolerances()
# option, Tolerances field, metavar, what it bounds
_TOLERANCE_OPTIONS = (
    ("--position-tol", "position_counts", "COUNTS", "positions, counts"),
    ("--velocity-tol", "velocity_counts_s", "COUNTS_S", "velocities, counts/s"),
    ("--pwm-tol", "pwm", "PWM", "PWM, of +-885"),
    ("--current-tol", "current_mA", "MA", "currents, mA"),
    ("--timing-tol", "timing_s", "S", "reply times, s"),
)


def _item_tolerance(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"must be ITEM=VALUE, not {text!r}")
    try:
        tol = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: the tolerance must be a number or inf, "
                                         f"not {value!r}") from None
    if not tol >= 0:
        raise argparse.ArgumentTypeError(f"{name}: the tolerance must be zero or more, not {tol}")
    return name, tol


class Replay(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        one_line_errors(p, PROG)
        p.add_argument("trace", metavar="TRACE", help="the recorded session (JSON lines)")
        where = p.add_mutually_exclusive_group()
        where.add_argument("--port", help="the device to replay against (a serial port or URL)")
        where.add_argument("--emulate", action="store_true",
                           help="replay against a fresh lockstep emulator instead")
        p.add_argument("--axes", type=positive(int), help="with --emulate: axes (default 3)")
        p.add_argument("--robot", metavar="NAME|FILE",
                       help="with --emulate: emulate this robot description instead of --axes")
        p.add_argument("--baud", type=positive(int), default=DEFAULT_BAUD,
                       help=f"--port's link rate (default {DEFAULT_BAUD})")
        for option, name, metavar, what in _TOLERANCE_OPTIONS:
            default = getattr(_DEFAULTS, name)
            p.add_argument(option, dest=name, type=non_negative(float), metavar=metavar,
                           default=default, help=f"{what} (default {default:g})")
        p.add_argument("--tol", type=_item_tolerance, action="append", default=[],
                       metavar="ITEM=VALUE",
                       help="any item's tolerance in its device units (repeatable; inf: skip)")
        p.add_argument("--limit", type=positive(int), default=20, metavar="N",
                       help="list the differences of at most N packets (default 20)")

    def run(self, args) -> int:
        from host.client import resolve_item
        from host.wire.replay import BoardLink, SerialLink, replay
        from host.wire.trace import read_trace

        if not args.emulate and not args.port:
            raise UsageError("give --port PORT or --emulate")
        if not args.emulate and (args.axes or args.robot):
            raise UsageError("--axes/--robot choose what --emulate emulates")
        if args.axes and args.robot:
            raise UsageError("--robot describes the axes; drop --axes")
        items = {resolve_item(name).name: value for name, value in args.tol}
        tol = Tolerances(**{name: getattr(args, name) for _, name, _, _ in _TOLERANCE_OPTIONS},
                         items=items)
        trace = read_trace(args.trace)
        if not any(e.dir == "tx" and e.kind == "instruction" for e in trace.entries):
            raise HilbridgeError(f"{args.trace}: nothing to replay (no host -> device packets)")
        if args.emulate:
            board = _lockstep_board(args)
            link = BoardLink(board)
        else:
            board, link = None, SerialLink(args.port, args.baud)
        try:
            result = replay(trace, link, tol)
        finally:
            link.close()
            if board is not None:
                board.close()
        print(result.report(args.limit))
        return 0 if result.ok else 1


def _lockstep_board(args):
    """The fresh lockstep board --emulate replays against (host.testing.board.make_board)."""
    from host.testing.board import make_board
    from host.testing.emulator import EmulatorConfig

    try:
        return make_board(EmulatorConfig(axes=args.axes, robot=args.robot))
    except ValueError as exc:
        raise HilbridgeError(f"--emulate: {exc}") from None
