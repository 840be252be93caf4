"""`hilbridge study montecarlo`: the spread of a gain set's step (rise, overshoot, settling,
stability) over plants that are not its own model. The gains are designed as `hilbridge tune`
designs them (--method, on the joint's model); each sample is a lockstep run of the emulated
firmware, through the wire, on a drive whose motor, load and friction are drawn within
--tolerance of that model (host.studies.montecarlo).

    hilbridge study montecarlo --robot hilbridge-3axis --joint 2 --samples 1000 \\
        --tolerance motor=10%,load=20%,friction=50% --report out/
    hilbridge study montecarlo --motor seed004 --method pole --samples 200 --json --csv s.csv

Prints p5/p50/p95 of each figure beside the nominal drive's; --json: `samples`, `failed` and
{p5, p50, p95, min, max} per metric (rise_s, overshoot_pct, settling_s, steady_state_error,
pm_deg, gm_db: the margins from the perturbed plant's sampled loop), the fractions stable and
settled, the worst case; --csv FILE one row per sample; --report DIR samples.csv, steps.png,
histograms.png, montecarlo.md. Exit status 1 when a sample could not be measured (each is listed)
or the run was interrupted (the samples so far are reported).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from host.cli.options import positive
from host.cli.study_options import EXECUTOR_OPTIONS, spread_options
from host.tuning import METHODS

DEFAULT_SAMPLES = 200
DEFAULT_METHOD = "margin"
SHOWN_FAILURES = 10

OPTIONS = (
    (("--robot",), {"metavar": "FILE", "help": "robot description (with --joint)"}),
    (("--motor",), {"metavar": "PRESET", "help": "motor preset (instead of --robot)"}),
    (("--joint",), {"metavar": "N", "help": "with --robot: the joint's ID or name"}),
    (("--method",), {"choices": METHODS, "default": DEFAULT_METHOD,
                     "help": f"the design whose gains are run (default {DEFAULT_METHOD})"}),
    (("--type",), {"dest": "kind", "choices": ("P", "PI", "PID"), "default": "PID",
                   "help": "controller (PID)"}),
    (("--pm",), {"type": float, "default": 60.0, "metavar": "DEG",
                 "help": "phase margin of the margin design (60)"}),
    (("--step",), {"type": positive(float), "default": 200.0, "metavar": "COUNTS",
                   "help": "the position step (default 200 counts)"}),
    *spread_options(DEFAULT_SAMPLES),
    *EXECUTOR_OPTIONS,
    (("--csv",), {"metavar": "FILE", "type": Path, "help": "write one row per sample to FILE"}),
)


def _design(robot, motor, joint, method, kind, pm, step):
    """(source, its method result) as `hilbridge tune` designs it on the model."""
    from host.errors import UsageError
    from host.tuning import methods, session

    if (robot is None) == (motor is None):
        raise UsageError("plant: give one of --robot FILE (with --joint) or --motor PRESET")
    if robot and joint is None:
        raise UsageError("plant: --robot needs --joint N (the joint's ID or name)")
    if not 0 < pm < 90:
        raise UsageError(f"--pm must be in (0, 90) deg, got {pm:g}")
    src = session.plant_source(motor=motor, robot=robot, joint=joint)
    try:
        (result,) = methods.run(src.g, [method], methods.TuneSpec(kind=kind, pm_deg=pm),
                                step_counts=step)
    except ValueError as exc:  # the predicted step of the design cannot be measured
        raise UsageError(f"{method}: {exc}") from None
    if result.pid is None:
        raise UsageError(f"{method}: {result.error}")
    return src, result


def _text(s) -> str:
    p = s.percentiles()
    rows = (("rise ms", "rise_s", 1e3, ".1f"), ("overshoot %", "overshoot_pct", 1, ".1f"),
            ("settling ms", "settling_s", 1e3, ".0f"), ("PM deg", "pm_deg", 1, ".1f"),
            ("GM dB", "gm_db", 1, ".1f"))
    pid = s.pid
    lines = [
        f"plant: {s.label}; gains {pid.method}: Kp {pid.kp:.4g}, Ki {pid.ki:.4g}, Kd {pid.kd:.4g}; "
        f"step {s.step_counts:g} counts",
        f"{s.samples} samples ({len(s.failed)} failed), tolerance {_tol(s)}, seed {s.seed}, on "
        f"{s.executor} in {s.wall_s:.1f} s",
        f"{'metric':<12} {'p5':>8} {'p50':>8} {'p95':>8} {'nominal':>8}",
    ]

    def cell(x, scale, spec):
        return "-" if x is None else format(x * scale, spec)

    for title, name, scale, spec in rows:
        nominal = None if s.nominal is None else getattr(s.nominal, name)
        lines.append(f"{title:<12} " + " ".join(
            f"{cell(v, scale, spec):>8}" for v in (p[name]["p5"], p[name]["p50"], p[name]["p95"],
                                                    nominal)))
    if p["stable_fraction"] is not None:
        lines.append(f"stable {p['stable_fraction'] * 100:.1f} % (sampled loop of each plant), "
                     f"settled {p['settled_fraction'] * 100:.1f} % (firmware step, 2 % band)")
    return "\n".join(lines)


def _tol(s) -> str:
    from host.studies.montecarlo import tolerance_text

    return tolerance_text(s.tolerance)


@dataclass
class MonteCarloStudy:
    """A Spread as `hilbridge study` reports it."""

    spread: object
    written: list[Path] = field(default_factory=list)

    @property
    def figures(self) -> dict:
        return {"study": "montecarlo", **self.spread.as_dict()}

    @property
    def ok(self) -> bool:
        s = self.spread
        return not (s.failed or s.nominal_error or s.interrupted)

    def lines(self) -> list[str]:
        s = self.spread
        out = _text(s).splitlines()
        if s.interrupted:
            out.append(f"interrupted: {len(s.results) + len(s.failed)} of {s.samples} samples "
                       "ran (the figures are theirs)")
        out += [f"error: sample {i}: {error}" for i, error in s.failed[:SHOWN_FAILURES]]
        if len(s.failed) > SHOWN_FAILURES:
            out.append(f"error: ... and {len(s.failed) - SHOWN_FAILURES} more failed samples")
        if s.nominal_error:
            out.append(f"error: the nominal drive: {s.nominal_error}")
        out += [f"wrote {p}" for p in self.written]
        return out

    def write_report(self, directory: Path) -> list[Path]:
        from host.studies import montecarlo

        return montecarlo.write_report(self.spread, Path(directory))


def run(*, robot: str | None = None, motor: str | None = None, joint: str | None = None,
        method: str = DEFAULT_METHOD, kind: str = "PID", pm: float = 60.0, step: float = 200.0,
        samples: int = DEFAULT_SAMPLES, tolerance: str | None = None, executor: str = "local",
        seed: int = 0, csv: Path | None = None) -> MonteCarloStudy:
    """The study as `hilbridge study montecarlo` runs it."""
    from host.cli.emulators import lockstep_emulator
    from host.studies import montecarlo

    tol = montecarlo.parse_tolerance(tolerance)
    src, design = _design(robot, motor, joint, method, kind, pm, step)
    s = montecarlo.spread(
        src.drive, design.pid, samples=samples, tolerance=tol,
        t_end_s=float(design.response.t[-1]), emulator=lockstep_emulator, step_counts=step,
        seed=seed, executor=executor, label=src.label)
    study = MonteCarloStudy(s)
    if csv is not None:
        study.written.append(montecarlo.write_csv(s, Path(csv)))
    return study


__all__ = ["OPTIONS", "MonteCarloStudy", "run"]
