"""`hilbridge tune`: design position-loop gains by five methods, run them on a device, report;
or the current loop and the cascade from the motor model (--loop current).
(coefficient-match, seed 004's table 1, runs when --methods names it.)

    hilbridge tune --motor seed004 --emulate --report out/      # lockstep emulator, full report
    hilbridge tune --robot arm.toml --joint 2 --port /dev/ttyUSB0 --methods relay,margin --json
    hilbridge tune --tf "1.5e9" "1 2.679e4 4.427e6 0" --type PI --pm 55
    hilbridge tune --motor seed004 --loop current --emulate     # current PI + mode 5 cascade

--loop current designs the current loop's PI from the motor's R and L (its zero on the electrical
pole, --wc its crossover) and mode 5's velocity/position loops on the closed current loop (--pm
the velocity loop's margin, default 45), then verifies a mode 0 current step (--current-step) and
a mode 5 position step (--step) against their predictions (docs/tuning.md).

Plant: a motor preset, a robot description's joint (its motor preset and gear ratio), or transfer
function coefficients (counts per PWM unit, highest power first). Device: --emulate runs the
experiments and the verification steps on the emulated firmware in lockstep (virtual time:
deterministic and fast; host.cli.emulators.lockstep_emulator: the CLI's embedded default, and it
still only talks to it through the wire); --port runs them on any port in realtime; neither:
model only (predictions, no measurement).

--robust: each design's step also runs on the lockstep firmware against --samples plants whose
motor, load and friction are drawn within --tolerance of the model's (the Monte Carlo of
`hilbridge study montecarlo`), and the pick is the design that holds across that spread (every
sample stable and settled, phase margin >= 30 deg and gain margin >= 6 dB on each) with the
shortest worst-case settling time; its worst case is stated.

    hilbridge tune --robot hilbridge-3axis --joint 2 --robust --samples 200 \
        --tolerance motor=10%,load=20%,friction=50%
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from typing import TYPE_CHECKING

from host.cli.command import Command, json_text
from host.cli.options import add_link_options, link_kwargs
from host.cli.study_options import (
    DEFAULT_SAMPLES_ROBUST,
    EXECUTOR_OPTIONS,
    add_options,
    spread_options,
)
from host.errors import UsageError
from host.tuning import ALL_METHODS, METHODS

if TYPE_CHECKING:
    from host.tuning import methods as tune_methods

# host.tuning.methods and .plant import python-control (about a second): the functions that need
# them import them, so every other command starts fast.

DEFAULT_STEP_COUNTS = 200
DEFAULT_PM_DEG = 60.0  # the position loop's; --loop current's velocity loop: 45 (tuning.current)
DEFAULT_CURRENT_STEP_MA = 300


def _spec(args) -> tune_methods.TuneSpec:
    from host.tuning import methods as tune_methods  # noqa: F811 (imported here at run time)

    pm = _pm(args, DEFAULT_PM_DEG)
    if not 0 < args.overshoot < 100:
        raise UsageError(f"--overshoot must be in (0, 100) %, got {args.overshoot:g}")
    if args.settling is not None and not args.settling > 0:
        raise UsageError(f"--settling must be > 0 s, got {args.settling:g}")
    if args.wc is not None and not args.wc > 0:
        raise UsageError(f"--wc must be > 0 rad/s, got {args.wc:g}")
    for name, value in (("--match-kp", args.match_kp), ("--match-wn", args.match_wn),
                        ("--match-zeta", args.match_zeta)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{name} must be > 0, got {value:g}")
    return tune_methods.TuneSpec(
        kind=args.type,
        pm_deg=pm,
        wc=args.wc,
        overshoot_pct=args.overshoot,
        settling_s=args.settling,
        match_kp=args.match_kp,
        match_wn_rad_s=args.match_wn,
        match_zeta=1.0 if args.match_zeta is None else args.match_zeta,
    )


def _pm(args, default: float) -> float:
    pm = default if args.pm is None else args.pm
    if not 0 < pm < 90:
        raise UsageError(f"--pm must be in (0, 90) deg, got {pm:g}")
    return pm


def _methods(text: str) -> list[str]:
    names = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in names if m not in ALL_METHODS]
    if bad or not names:
        raise UsageError(
            f"unknown method(s) {', '.join(bad) or '(none)'}; methods are "
            f"{','.join(ALL_METHODS)}"
        )
    return names


def _fmt(x, spec=".3g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def table_text(results) -> str:
    w = max([10] + [len(r.method) for r in results])
    head = (
        f"{'method':<{w}} {'Kp':>9} {'Ki':>9} {'Kd':>9} {'P/I/D (table)':>17} {'PM deg':>7} "
        f"{'GM dB':>6} {'wc r/s':>7} {'rise ms':>13} {'OS %':>11} {'settle ms':>13} {'mism %':>7}"
    )
    lines = [head]
    for r in results:
        if r.pid is None:
            lines.append(f"{r.method:<{w}} error: {r.error}")
            continue
        d = r.as_dict()
        tab = d["table"]
        raw = "/".join(str(v) for v in tab.values()) if "error" not in tab else "out of range"
        m = r.measured_step

        def pm(pred, meas, scale=1.0, spec=".0f", m=m):
            p = _fmt(pred * scale, spec)
            return p if m is None else f"{p}/{_fmt(meas * scale, spec)}"

        lines.append(
            f"{r.method:<{w}} {r.pid.kp:>9.4g} {r.pid.ki:>9.4g} {r.pid.kd:>9.3g} {raw:>17} "
            f"{r.loop.pm_deg:>7.1f} {_fmt(r.loop.gm_db, '.1f'):>6} {r.loop.wc_rad_s:>7.0f} "
            f"{pm(r.step.rise_s, m and m.rise_s, 1e3, '.1f'):>13} "
            f"{pm(r.step.overshoot_pct, m and m.overshoot_pct, 1, '.1f'):>11} "
            f"{pm(r.step.settling_s, m and m.settling_s, 1e3, '.0f'):>13} "
            f"{_fmt(r.mismatch_pct, '.2f'):>7}"
            + (f"  ({r.measure_error})" if r.measure_error else "")
        )
    return "\n".join(lines)


def _device(args, src, stack):
    """(device, emulator factory, label) that --emulate / --port ask for (None, None: model)."""
    if args.emulate:
        if src.drives is None:
            raise UsageError(
                "--emulate needs a motor preset or a robot joint with motors on IDs 1..N "
                "(a transfer function has no emulator)"
            )
        from host.cli.emulators import lockstep_emulator

        return None, lockstep_emulator, "emulator (lockstep)"
    if args.port:
        from host.connect import connect

        device = stack.enter_context(
            connect(
                args.port,
                face="dynamixel",
                robot=None,
                ids=[src.dxl_id],
                baudrate=args.baud,
                **link_kwargs(args),
            )
        )
        return device, None, f"{args.port} (realtime)"
    return None, None, "model only"


def _margin_text(name: str, m) -> str:
    gm = "inf" if math.isinf(m.gm) else f"{20 * math.log10(m.gm):.1f}"
    return f"{name} PM {m.pm_deg:.1f} deg, GM {gm} dB, wc {m.wc_rad_s:.0f} rad/s"


def current_text(out) -> str:
    """--loop current's result as text."""
    c, x = out.current, out.cascade
    items = ", ".join(f"{k.lower()} {v}" for k, v in {**c.items(), **x.items()}.items())
    lines = [
        f"plant: {out.plant}; device: {out.device}",
        f"current loop: PI zero on the electrical pole, closed-loop pole {out.pole:g}: "
        f"Kii {c.kii:.4g} PWM/(mA s), Kip {c.kip:.4g} PWM/mA, Kff {c.kff:.4g} PWM s/count",
        f"cascade (mode 5): Kpp {x.kpp:.4g} /s, Kvp {x.kvp:.4g} mA/(count/s), Kvi {x.kvi:.4g} "
        f"mA/count; dead band {x.dead_band_counts():.1f} counts",
        f"items: {items}",
        "margins: " + "; ".join(_margin_text(n, m) for n, m in out.margins.items()),
    ]
    for label, step, scale, unit in (("current step (mode 0)", out.current_step, 1e3, "ms"),
                                     ("position step (mode 5)", out.cascade_step, 1e3, "ms")):
        p = step.metrics(step.predicted)
        text = (f"{label} {step.setpoint:g} {step.unit}: rise {p.rise_s * scale:.1f} {unit}, "
                f"overshoot {_fmt(p.overshoot_pct, '.1f')} %, settling "
                f"{_fmt(p.settling_s * scale, '.0f')} {unit} predicted")
        if step.measured is not None:
            m = step.metrics(step.measured)
            text += (f"; measured {m.rise_s * scale:.1f} {unit}, {_fmt(m.overshoot_pct, '.1f')} "
                     f"%, {_fmt(m.settling_s * scale, '.0f')} {unit}, final "
                     f"{step.measured.y[-1]:g}, mismatch {step.mismatch_pct():.2f} %")
        lines.append(text)
    return "\n".join(lines)


def _tune_current(args, src) -> int:
    from host.tuning import current as cur
    from host.tuning.current_session import tune_current

    if args.report:
        raise UsageError("--report: the current loop has no report yet (use --json)")
    if args.robust:
        raise UsageError("--robust: the spread of perturbed plants is the position loop's (not "
                         "with --loop current)")
    pm = _pm(args, cur.DEFAULT_VELOCITY_PM_DEG)
    pole = cur.DEFAULT_POLE
    with contextlib.ExitStack() as stack:
        device, emulator, device_label = _device(args, src, stack)
        try:
            if args.wc is not None:
                pole = cur.pole_of_crossover(args.wc)
            out = tune_current(src, pole, pm, current_step_mA=args.current_step,
                               step_counts=round(args.step), device=device,
                               device_label=device_label, emulator=emulator)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    print(json_text(out.as_dict()) if args.json else current_text(out))
    for why in out.failures:
        print(f"hilbridge tune: error: {why}", file=sys.stderr)
    return 0 if out.ok else 1


def _robust(args, src):
    """The RobustSpec of --robust (None without it)."""
    if not args.robust:
        return None
    if src.drive is None:
        raise UsageError("--robust needs a motor preset or a robot joint (a transfer function "
                         "has no drive to perturb)")
    from host.cli.emulators import lockstep_emulator
    from host.studies.montecarlo import RobustSpec, parse_tolerance

    return RobustSpec(lockstep_emulator, args.samples, parse_tolerance(args.tolerance),
                      args.seed, args.executor)


def robust_text(pick) -> str:
    """Each design's worst case over the spread, and the pick."""
    from host.studies.montecarlo import tolerance_text

    first = next(iter(pick.spreads.values()))
    lines = [
        f"robust: {first.samples} perturbed plants ({tolerance_text(first.tolerance)}, seed "
        f"{first.seed}), lockstep firmware, on {first.executor}; worst case per design:",
        f"{'method':<10} {'holds':>5} {'failed':>6} {'unstable':>8} {'unsettled':>9} "
        f"{'rise ms':>8} {'OS %':>6} {'settle ms':>9} {'PM deg':>7}",
    ]
    for method, sp in pick.spreads.items():
        w = sp.worst()
        if not sp.results:
            lines.append(f"{method:<10} {'no':>5} {w['failed']:>6}  (no sample ran)")
            continue
        lines.append(
            f"{method:<10} {'yes' if pick.holds(method) else 'no':>5} {w['failed']:>6} "
            f"{w['unstable']:>8} "
            f"{w['unsettled']:>9} {_fmt(w['rise_s'] and w['rise_s'] * 1e3, '.1f'):>8} "
            f"{_fmt(w['overshoot_pct'], '.1f'):>6} "
            f"{_fmt(w['settling_s'] and w['settling_s'] * 1e3, '.0f'):>9} "
            f"{_fmt(w['pm_deg'], '.1f'):>7}"
        )
    lines.append(f"holds: every plant stable and settled, PM >= {pick.min_pm_deg:g} deg, GM >= "
                 f"{pick.min_gm_db:g} dB")
    if pick.method is None:
        lines.append("robust pick: none (no design holds across the spread)")
    else:
        w = pick.worst
        lines.append(
            f"robust pick: {pick.method}; worst case over {first.samples} plants: rise "
            f"{w['rise_s'] * 1e3:.1f} ms, overshoot {w['overshoot_pct']:.1f} %, settling "
            f"{w['settling_s'] * 1e3:.0f} ms, phase margin {_fmt(w['pm_deg'], '.1f')} deg"
        )
    return "\n".join(lines)


def _tune(args) -> int:
    from host.tuning import session

    if args.robot and args.joint is None:
        raise UsageError("plant: --robot needs --joint N (the joint's ID or name)")
    src = session.plant_source(
        motor=args.motor, robot=args.robot, joint=args.joint, tf=args.tf, dxl_id=args.id
    )
    if args.step == 0:
        raise UsageError("--step must be a non-zero number of counts")
    if args.loop == "current":
        return _tune_current(args, src)
    spec = _spec(args)
    names = _methods(args.methods)
    robust = _robust(args, src)
    with contextlib.ExitStack() as stack:
        device, emulator, device_label = _device(args, src, stack)
        try:
            out = session.tune(
                src,
                names,
                spec,
                step_counts=args.step,
                device=device,
                device_label=device_label,
                emulator=emulator,
                report_dir=args.report,
                robust=robust,
            )
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if out.report_paths:
            print(f"wrote {', '.join(str(p) for p in out.report_paths)}", file=sys.stderr)
    if args.json:
        print(json_text(out.as_dict()))
    else:
        print(f"plant: {src.label}; device: {device_label}; step {args.step:g} counts")
        print(table_text(out.results))
        if out.measured:
            print("rise/overshoot/settling: predicted/measured; mism: RMS(pred - meas), % of step")
        if out.robust is not None and out.robust.spreads:
            print(robust_text(out.robust))
    for r in out.failed:
        print(
            f"hilbridge tune: error: {r.method}: {r.error or r.measure_error}",
            file=sys.stderr,
        )
    if out.robust is not None:
        if any(sp.interrupted for sp in out.robust.spreads.values()):
            print("hilbridge tune: interrupted during --robust", file=sys.stderr)
            return 130
        if out.robust.method is None:
            print("hilbridge tune: error: --robust: no design holds across the spread",
                  file=sys.stderr)
            return 1
    return 1 if out.failed else 0


class Tune(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        src = p.add_mutually_exclusive_group(required=True)
        src.add_argument(
            "--motor", metavar="PRESET", help="motor preset (see: hilbridge emulate --list-motors)"
        )
        src.add_argument("--robot", metavar="FILE", help="robot description TOML (with --joint)")
        src.add_argument(
            "--tf",
            nargs=2,
            metavar=("NUM", "DEN"),
            help='transfer function counts/PWM, e.g. --tf "1.5e9" "1 2.68e4 4.43e6 0"',
        )
        p.add_argument("--joint", metavar="N", help="with --robot: the joint's ID or name")
        p.add_argument("--id", type=int,
                       help="Dynamixel ID to tune (default 1, or the joint's ID)")
        dev = p.add_mutually_exclusive_group()
        dev.add_argument("--emulate", action="store_true",
                         help="run the experiments on the emulated firmware in lockstep")
        add_link_options(p, port_group=dev,
                         port_help="run them on this port in realtime (default $HILBRIDGE_PORT)")
        p.add_argument(
            "--methods",
            default=",".join(METHODS),
            help=f"comma-separated (default {','.join(METHODS)}; also "
                 f"{','.join(m for m in ALL_METHODS if m not in METHODS)}: seed 004's table 1)",
        )
        p.add_argument("--type", choices=("P", "PI", "PID"), default="PID",
                       help="controller (PID)")
        p.add_argument("--loop", choices=("position", "current"), default="position",
                       help="position: the position loop's PID by --methods (default); "
                            "current: the current loop's PI from the motor's R and L and mode "
                            "5's cascade on it")
        p.add_argument("--pm", type=float, metavar="DEG",
                       help="phase margin (60; --loop current: the velocity loop's, 45)")
        p.add_argument("--wc", type=float, metavar="RAD_S",
                       help="crossover (default: chosen; --loop current: the current loop's, "
                            "505 = closed-loop pole 0.5)")
        p.add_argument("--overshoot", type=float, default=5.0, metavar="PCT",
                       help="pole: overshoot")
        p.add_argument("--settling", type=float, metavar="S", help="pole: 2 %% settling time")
        p.add_argument("--match-kp", type=float, metavar="KP",
                       help="coefficient-match: Kp, PWM/count (default: the seed's 1 V/rad on a "
                            "motor plant, 1 on a transfer function)")
        p.add_argument("--match-wn", type=float, metavar="RAD_S",
                       help="coefficient-match: the prototype's w (default: the seed's sqrt(K), "
                            "K the motor's torque constant; needed with --tf)")
        p.add_argument("--match-zeta", type=float, metavar="ZETA",
                       help="coefficient-match: the prototype's damping ratio (default 1, as "
                            "table 1)")
        p.add_argument(
            "--step",
            type=float,
            default=DEFAULT_STEP_COUNTS,
            metavar="COUNTS",
            help=f"verification step (default {DEFAULT_STEP_COUNTS} counts)",
        )
        p.add_argument("--current-step", type=int, default=DEFAULT_CURRENT_STEP_MA,
                       metavar="MA",
                       help=f"--loop current: the mode 0 verification step (default "
                            f"{DEFAULT_CURRENT_STEP_MA} mA)")
        p.add_argument("--report", metavar="DIR",
                       help="write report.html, report.md and PNGs to DIR")
        p.add_argument("--json", action="store_true", help="print the results as JSON")
        rob = p.add_argument_group("robust (each design against a spread of perturbed plants)")
        rob.add_argument("--robust", action="store_true",
                         help="pick the design that holds across the spread, its worst case "
                              "stated (lockstep firmware)")
        add_options(rob, spread_options(DEFAULT_SAMPLES_ROBUST) + EXECUTOR_OPTIONS)

    def run(self, args) -> int:
        return _tune(args)
