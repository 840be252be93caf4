"""`hilbridge teach`: program the arm by moving it by hand (seed 000), then play the points back.

    hilbridge teach record --port P --out points.csv [--rest 1.0] [--duration S] [--robot R]
    hilbridge teach play points.csv --port P [--k 245 --b 45 --i 19] [--segment 3] [--dwell 1]

record: teach mode (Current mode, k = b = i = 0: the arm carries its own weight, with the
hand-guiding terms of host/arm/teach.py) until Ctrl-C, SIGTERM or --duration; a point is saved
each time the arm has rested for --rest seconds (end effector slower than 10 mm/s) at least
50 mm from the last one, and at once on SIGUSR1 or Enter. Each point is printed as it is saved;
the file is CSV t,x,y,z,q1..qn (s, m, rad), which `teach play` and `hilbridge path` read.

play: the impedance controller visits the points in order from where the arm is, --segment
seconds a point along --profile, dwelling --dwell seconds at each, and prints how close each
visit came (the default gains are seed 001 Table 4's Bees result for the sinusoidal function).

Both end with the axes back in Position mode where the arm is (--release: torque off). Exit
status 1 for what the device or a file refuses (no point saved is not an error: the file then
has only its header), 2 for a bad command line.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

import numpy as np

from host.arm.trajectory import PROFILES
from host.cli.command import Command, json_text
from host.cli.impedance import DeviceLoop, add_gains, add_loop_options, loop_figures
from host.cli.move import _load
from host.cli.options import non_negative, positive


def _point_line(p) -> str:
    xyz = ", ".join(f"{v:.4f}" for v in p.xyz_m)
    return f"point {p.why} at {p.t_s:.2f} s: ({xyz}) m"


def _listen_for_enter(ask) -> None:
    """A daemon thread: every line on stdin asks for a point (EOF, or a stdin that cannot be
    read, ends it)."""
    def read():
        try:
            for _ in sys.stdin:
                ask()
        except (OSError, ValueError):  # closed, or not readable (a test runner's)
            return

    threading.Thread(target=read, name="teach-enter", daemon=True).start()


class Teach(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
        rec = sub.add_parser("record", help="teach mode: save points where the arm rests",
                             description=__doc__,
                             formatter_class=argparse.RawDescriptionHelpFormatter)
        rec.add_argument("--out", required=True, type=Path, metavar="FILE",
                         help="the taught points (CSV t,x,y,z,q1..qn)")
        rec.add_argument("--rest", type=positive(float, at_most=60.0), default=1.0, metavar="S",
                         help="save a point after the arm rested this long (default 1)")
        rec.add_argument("--duration", type=positive(float, at_most=86400.0), metavar="S",
                         help="stop after S seconds (default: at Ctrl-C / SIGTERM)")
        add_loop_options(rec)
        play = sub.add_parser("play", help="visit taught points with impedance control",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
        play.add_argument("file", type=Path, metavar="FILE", help="taught points")
        add_gains(play)
        play.add_argument("--segment", type=positive(float, at_most=3600.0), default=3.0,
                          metavar="S", help="seconds to each point (default 3)")
        play.add_argument("--dwell", type=non_negative(float), default=1.0, metavar="S",
                          help="seconds at each point (default 1)")
        play.add_argument("--profile", choices=PROFILES, default="sinusoidal",
                          help="shape of each segment (default sinusoidal)")
        add_loop_options(play)

    def run(self, args) -> int:
        return self._record(args) if args.action == "record" else self._play(args)

    def _record(self, args) -> int:
        from host.arm.teach import Recorder, teach_controller, write_points

        _, robot = _load(args.robot)
        controller = teach_controller(robot.description)
        say = (lambda p: None) if args.json else (lambda p: print(_point_line(p), flush=True))
        with DeviceLoop(args, robot, controller) as loop:
            q, _, _ = loop.joints()
            x0 = controller.chain.position(q)
            recorder = Recorder(rest_s=args.rest, on_point=say, origin_m=tuple(x0))
            old = {s: signal.signal(s, h) for s, h in (
                (signal.SIGUSR1, lambda *_: recorder.ask()),
                (signal.SIGINT, lambda *_: loop.stop()))}
            _listen_for_enter(recorder.ask)
            try:
                run = loop.run(lambda t: (x0, np.zeros(3)),
                               args.duration if args.duration is not None else float("inf"),
                               on_period=recorder.on_period)
            finally:
                for s, h in old.items():
                    signal.signal(s, h)
        write_points(args.out, recorder.points)
        run.raise_for_stop()  # the points saved before are in the file
        figures = {"out": str(args.out), "points": [
            {"t_s": p.t_s, "xyz_m": list(p.xyz_m), "q_rad": list(p.q_rad), "why": p.why}
            for p in recorder.points], "stopped": run.stopped} | loop_figures(run)
        if args.json:
            print(json_text(figures))
        else:
            print(f"wrote {len(recorder.points)} points to {args.out}")
        return 0

    def _play(self, args) -> int:
        from host.arm.impedance import Gains, ImpedanceController
        from host.arm.teach import play, read_taught

        chain, robot = _load(args.robot)
        points = read_taught(args.file)
        controller = ImpedanceController.for_robot(robot.description,
                                                   Gains(args.k, args.b, args.i))
        with DeviceLoop(args, robot, controller) as loop:
            visits, run = play(loop, points, segment_s=args.segment, dwell_s=args.dwell,
                               profile=args.profile)
        run.raise_for_stop()
        figures = {"file": str(args.file), "visits": [
            {"point_m": list(v.point_m), "reached_m": list(v.reached_m), "error_m": v.error_m}
            for v in visits], "error_max_m": max(v.error_m for v in visits),
            "gains": {"k_n_m": args.k, "b_n_s_m": args.b, "i_n_m_s": args.i}} | \
            loop_figures(run)
        if args.json:
            print(json_text(figures))
        else:
            for k, v in enumerate(visits, start=1):
                print(f"point {k}: error {v.error_m * 1e3:.1f} mm")
            print(f"largest error {figures['error_max_m'] * 1e3:.1f} mm; loop "
                  f"{figures['achieved_rate_hz']:.1f} Hz, period p99 "
                  f"{figures['period_p99_s'] * 1e3:.3f} ms")
        return 0
