"""`hilbridge impedance`: the end effector to a Cartesian point under impedance control.

    hilbridge impedance --port P [--robot seed3dof] --k 245 --b 45 --i 19 X Y Z
                        [--duration 3] [--settle 2] [--profile sinusoidal] [--rate 500] [--json]

Every joint goes to Current mode (Operating Mode 0) with its drive's current-loop gains and a
Current Limit raised for the arm's weight (the seed arm's shoulder needs 3.94 A stretched out;
the factory limit is 3000 mA: docs/impedance.md), the bus watchdog on; then the loop runs at
--rate (one SYNC_READ of the joints, the controller's step, one SYNC_WRITE of Goal Current a
period; host/arm/impedance_loop.py): the desired position moves from where the arm is to
(X, Y, Z) along --profile in --duration, then holds for --settle. Impedance law: seed 001 eq.
12 and 15 with gravity compensation (host/arm/impedance.py), k N/m, b N s/m, i N/(m s).
Afterwards the axes return to Position mode where the arm is (--release: torque off instead;
an arm falls).

Prints the final and peak error and the loop's period figures; --json: {"target_m",
"reached_m", "final_error_m", "peak_error_m", "rate_hz", "period_median_s", "period_p99_s",
"jitter_p99_s", "late", "current_limits_ma", ...}. Exit status 1 for a refused move (an
unreachable point, no device) or a loop that went unstable (the gains named), 2 for a bad
command line.
"""

from __future__ import annotations

import argparse
import signal

import numpy as np

from host.arm.impedance import SEED001_BEES_GAINS, Gains, ImpedanceController
from host.arm.impedance_loop import target_of
from host.arm.trajectory import PROFILES, sequence
from host.cli.command import Command, json_text
from host.cli.move import _connect, _load
from host.cli.options import add_link_options, finite, non_negative, positive

DEFAULT_ROBOT = "seed3dof"


def add_loop_options(p: argparse.ArgumentParser) -> None:
    """The options of a command that runs the impedance loop on a device."""
    add_link_options(p)
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help=f"robot description the device serves (default {DEFAULT_ROBOT})")
    p.add_argument("--rate", type=positive(float, at_least=1.0, at_most=2000.0), default=500.0,
                   metavar="HZ", help="loop rate, 1..2000 (default 500)")
    p.add_argument("--watchdog", type=positive(float, at_least=0.02, at_most=2.54),
                   default=0.1, metavar="S",
                   help="bus watchdog: torque off when the host is silent this long (default 0.1)")
    p.add_argument("--release", action="store_true",
                   help="torque off at the end (default: back to Position mode where the arm is)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def add_gains(p: argparse.ArgumentParser, default: Gains = SEED001_BEES_GAINS) -> None:
    k, b, i = default.k_n_m, default.b_n_s_m, default.i_n_m_s
    p.add_argument("--k", type=non_negative(float), default=k, metavar="N/M",
                   help=f"stiffness k, N/m (default {k:g})")
    p.add_argument("--b", type=non_negative(float), default=b, metavar="NS/M",
                   help=f"damping b, N s/m (default {b:g})")
    p.add_argument("--i", type=non_negative(float), default=i, metavar="N/(MS)",
                   help=f"integral gain i, N/(m s) (default {i:g})")


def loop_figures(run) -> dict:
    return {"rate_hz": run.rate_hz, "periods": len(run.t_s),
            "achieved_rate_hz": run.achieved_rate_hz, "period_median_s": run.period_median_s,
            "period_p99_s": run.period_p99_s, "jitter_p99_s": run.jitter_p99_s,
            "late": run.late}


class DeviceLoop:
    """A connected device's WireLoop for the controller: started in Current mode, then, however
    the block ends (an error, Ctrl-C, SIGTERM), back in Position mode (or released)."""

    def __init__(self, args, robot, controller):
        from host.arm.impedance_loop import WireLoop

        self.args, self.robot = args, robot
        self.dev = _connect(args, robot)
        try:
            self.loop = WireLoop(self.dev, controller, rate_hz=args.rate,
                                 watchdog_s=args.watchdog)
        except BaseException:
            self.dev.close()
            raise

    def __enter__(self):
        self._old = signal.signal(signal.SIGTERM, lambda *_: self.loop.stop())
        try:
            self.loop.start([j.drive for j in self.robot.description.model().joints])
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.loop

    def __exit__(self, *exc) -> None:
        try:
            if self.args.release:
                self.loop.release()
            else:
                self.loop.hold()
        finally:
            signal.signal(signal.SIGTERM, self._old)
            self.dev.close()


class Impedance(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        for axis in ("x", "y", "z"):
            p.add_argument(axis, type=finite, metavar=axis.upper(), help=f"{axis}, m (base frame)")
        add_gains(p)
        p.add_argument("--duration", type=positive(float, at_most=3600), default=3.0,
                       metavar="S", help="time for the desired position to get there (default 3)")
        p.add_argument("--settle", type=non_negative(float), default=2.0, metavar="S",
                       help="then held there this long (default 2)")
        p.add_argument("--profile", choices=PROFILES, default="sinusoidal",
                       help="shape of the desired motion (default sinusoidal, seed 001 eq. 17)")
        add_loop_options(p)

    def run(self, args) -> int:
        from host.arm.ik import solve_position

        chain, robot = _load(args.robot)
        target = np.array([args.x, args.y, args.z])
        solve_position(chain, target)  # unreachable: its distance, before connecting
        controller = ImpedanceController.for_robot(robot.description,
                                                   Gains(args.k, args.b, args.i))
        with DeviceLoop(args, robot, controller) as loop:
            q, _, _ = loop.joints()
            start = chain.position(q)
            traj = sequence(args.profile, [0.0, args.duration], [start, target], args.rate)
            run = loop.run(target_of(traj), args.duration + args.settle)
        run.raise_for_stop()
        err = np.linalg.norm(run.x_m - target, axis=-1)
        figures = {"target_m": target.tolist(), "start_m": start.tolist(),
                   "reached_m": run.x_m[-1].tolist(), "final_error_m": float(err[-1]),
                   "peak_error_m": float(np.max(run.error_m)),
                   "gains": {"k_n_m": args.k, "b_n_s_m": args.b, "i_n_m_s": args.i},
                   "current_limits_ma": [d.current_limit_ma for d in controller.drives],
                   "stopped": run.stopped} | loop_figures(run)
        if args.json:
            print(json_text(figures))
        else:
            r = ", ".join(f"{v:.4f}" for v in figures["reached_m"])
            print(f"reached ({r}) m: final error {figures['final_error_m'] * 1e3:.1f} mm, peak "
                  f"tracking error {figures['peak_error_m'] * 1e3:.1f} mm; loop "
                  f"{figures['achieved_rate_hz']:.1f} Hz, period p99 "
                  f"{figures['period_p99_s'] * 1e3:.3f} ms, {figures['late']} late")
        return 0
