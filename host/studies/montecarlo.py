"""Monte Carlo: one gain set against plants that are not its own model. Each sample is a lockstep
run of the emulated firmware (the position step host.tuning.experiments.DeviceExperiments.step
makes, through the wire) on a drive whose parameters are drawn within a tolerance of the nominal
drive the gains were designed on.

    from host.studies.montecarlo import spread, parse_tolerance
    out = spread(drive, pid, samples=1000, tolerance=parse_tolerance("motor=10%,friction=50%"),
                 t_end_s=0.26, emulator=lockstep_emulator, executor="local")
    out.percentiles()["overshoot_pct"]["p95"], out.worst(), out.failed

Tolerance groups, each parameter of a group multiplied by its own factor drawn uniformly in
[1 - t, 1 + t] (a tolerance band as datasheets give one: every value in it equally likely):
    motor     R_ohm, L_H, and the torque constant Kt = Ke (one factor: in SI they are one constant)
    load      the inertia the motor shaft moves: rotor, gearbox input and joint load (one factor,
              so J_total scales by it whatever part of it the nominal drive holds)
    friction  viscous b and Coulomb tau_c (a factor each)

Per sample: rise time (10-90 %), overshoot and settling time (2 % band) of the firmware's step
(host.tuning.metrics.step_metrics), `settled` (the last 10 % of the record inside the 2 % band),
and from the perturbed plant's sampled loop with these gains (host.tuning.discrete.check): phase
and gain margins and `stable` (every closed-loop pole inside the unit circle). The factors are
drawn here, before the batch, from one seeded Generator, so a seed gives the same samples on
every executor. A sample whose step cannot be measured (it never rises through 90 %) is a failed
case, reported with its error.

The emulator is a factory drives -> context manager yielding a Device (the CLI passes
host.cli.emulators.lockstep_emulator: only the CLI starts a sim_device); it must be picklable (a
module-level function) to reach pool workers.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from host.errors import UsageError
from host.studies import batch

GROUPS = {
    "motor": ("R", "L", "k"),
    "load": ("J",),
    "friction": ("b", "tau_c"),
}
DEFAULT_TOLERANCE = {"motor": 0.10, "load": 0.20, "friction": 0.50}
FACTORS = ("R", "L", "k", "J", "b", "tau_c")
METRICS = ("rise_s", "overshoot_pct", "settling_s", "steady_state_error", "pm_deg", "gm_db")
FLAGS = ("stable", "settled")
SETTLING_BAND = 0.02
TAIL_FRACTION = 0.1  # `settled`: the last tenth of the record


def tolerance_text(tolerance: dict[str, float]) -> str:
    return ",".join(f"{k}={v * 100:g}%" for k, v in tolerance.items())


def parse_tolerance(text: str | None) -> dict[str, float]:
    """`motor=10%,load=20%,friction=50%` -> {group: fraction}; groups not named get 0 (held at
    nominal); None gives DEFAULT_TOLERANCE. UsageError naming a bad part and the limit."""
    if text is None:
        return dict(DEFAULT_TOLERANCE)
    out = dict.fromkeys(GROUPS, 0.0)
    for part in (p.strip() for p in text.split(",") if p.strip()):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in GROUPS:
            raise UsageError(f"--tolerance {part!r}: give NAME=PERCENT%, NAME one of "
                             f"{', '.join(GROUPS)}")
        try:
            pct = float(value.strip().removesuffix("%"))
        except ValueError:
            raise UsageError(f"--tolerance {part!r}: {value!r} is not a percentage") from None
        if not 0.0 <= pct < 100.0:
            raise UsageError(f"--tolerance {part!r}: a tolerance must be in [0, 100) % (at "
                             "100 % a parameter could reach 0)")
        out[name] = pct / 100.0
    return out


@dataclass(frozen=True)
class Factors:
    """Multipliers on the nominal drive's parameters (1: nominal)."""

    R: float = 1.0
    L: float = 1.0
    k: float = 1.0
    J: float = 1.0
    b: float = 1.0
    tau_c: float = 1.0


def draw_factors(tolerance: dict[str, float], n: int, rng: np.random.Generator) -> list[Factors]:
    """n sets of factors, each uniform in [1 - t, 1 + t] for its group's tolerance t."""
    t = np.array([tolerance.get(g, 0.0) for f in FACTORS for g, fs in GROUPS.items() if f in fs])
    u = rng.uniform(-1.0, 1.0, size=(n, len(FACTORS)))
    return [Factors(*map(float, 1.0 + row * t)) for row in u]


def perturbed(drive, f: Factors):
    """The drive with its parameters scaled by f (motor_models.dc_motor.Drive is frozen)."""
    m = drive.motor
    motor = dataclasses.replace(
        m, R_ohm=m.R_ohm * f.R, L_H=m.L_H * f.L, Kt_Nm_per_A=m.Kt_Nm_per_A * f.k,
        Ke_V_s_per_rad=m.Ke_V_s_per_rad * f.k, J_kg_m2=m.J_kg_m2 * f.J,
        b_Nm_s_per_rad=m.b_Nm_s_per_rad * f.b, tau_c_Nm=m.tau_c_Nm * f.tau_c,
    )
    gearbox = dataclasses.replace(drive.gearbox, J_input_kg_m2=drive.gearbox.J_input_kg_m2 * f.J)
    return dataclasses.replace(drive, motor=motor, gearbox=gearbox,
                               load_J_kg_m2=drive.load_J_kg_m2 * f.J)


@dataclass(frozen=True)
class Sample:
    """One case: the perturbed drive, the gains and the step to run on it."""

    index: int
    factors: Factors
    drive: object
    pid: object
    step_counts: float
    t_end_s: float


@dataclass(frozen=True)
class SampleResult:
    index: int
    factors: Factors
    rise_s: float
    overshoot_pct: float
    settling_s: float
    steady_state_error: float
    pm_deg: float
    gm_db: float
    stable: bool
    settled: bool
    t: np.ndarray
    y: np.ndarray


def run_sample(emulator: Callable, sample: Sample) -> SampleResult:
    """The firmware's step on the sample's drive (a 1-axis board, ID 1), its figures, and the
    perturbed plant's sampled-loop check."""
    from host.tuning import discrete, metrics, plant
    from host.tuning.experiments import DeviceExperiments

    with emulator([sample.drive]) as device:
        resp = DeviceExperiments(device, 1).step(sample.pid, sample.step_counts, sample.t_end_s)
    fw = discrete.FirmwareLoop()
    m = metrics.step_metrics(resp.t, resp.y, sample.step_counts, resp.u, u_limit=fw.pwm_limit,
                             settling_band=SETTLING_BAND)
    loop = discrete.check(plant.from_drive(sample.drive), sample.pid, fw)
    tail = resp.y[-max(1, int(len(resp.y) * TAIL_FRACTION)):]
    settled = bool(np.all(np.abs(tail - sample.step_counts)
                          <= SETTLING_BAND * abs(sample.step_counts)))
    return SampleResult(sample.index, sample.factors, m.rise_s, m.overshoot_pct, m.settling_s,
                        m.steady_state_error, loop.pm_deg, loop.gm_db, loop.stable, settled,
                        resp.t, resp.y)


def _json_number(x: float):
    return float(x) if math.isfinite(x) else None


@dataclass
class Spread:
    """What the samples showed: their results (case order), the failed ones with their errors,
    the nominal drive's run beside them."""

    label: str
    pid: object
    tolerance: dict[str, float]
    samples: int
    results: list[SampleResult]
    failed: list[tuple[int, str]]
    nominal: SampleResult | None
    executor: str
    wall_s: float
    interrupted: bool = False
    nominal_error: str = ""
    seed: int | None = None
    step_counts: float = 0.0
    paths: list[Path] = field(default_factory=list)

    def values(self, metric: str) -> np.ndarray:
        return np.array([getattr(r, metric) for r in self.results], dtype=float)

    def percentiles(self) -> dict[str, dict[str, float | None]]:
        """p5/p50/p95 (and min/max) per metric over the samples that ran; the flags as the
        fraction of samples for which they hold."""
        out: dict = {}
        for name in METRICS:
            v = self.values(name)
            if v.size == 0:
                out[name] = dict.fromkeys(("p5", "p50", "p95", "min", "max"))
                continue
            # 'nearest': a percentile is a sample's value (an inf margin stays an inf, not nan)
            p5, p50, p95 = np.percentile(v, [5, 50, 95], method="nearest")
            out[name] = {"p5": p5, "p50": p50, "p95": p95, "min": v.min(), "max": v.max()}
            out[name] = {k: _json_number(x) for k, x in out[name].items()}
        for name in FLAGS:
            v = self.values(name)
            out[f"{name}_fraction"] = float(v.mean()) if v.size else None
        return out

    def worst(self) -> dict[str, float | int | None]:
        """The worst case over the samples: the longest rise and settling, the largest
        overshoot, the smallest margins, and how many samples were unstable, unsettled or
        failed."""
        if not self.results:
            return {"failed": len(self.failed)}
        return {
            "rise_s": _json_number(self.values("rise_s").max()),
            "overshoot_pct": _json_number(self.values("overshoot_pct").max()),
            "settling_s": _json_number(self.values("settling_s").max()),
            "pm_deg": _json_number(self.values("pm_deg").min()),
            "gm_db": _json_number(self.values("gm_db").min()),
            "unstable": int(sum(not r.stable for r in self.results)),
            "unsettled": int(sum(not r.settled for r in self.results)),
            "failed": len(self.failed),
        }

    def holds(self, min_pm_deg: float = 0.0, min_gm_db: float = 0.0) -> bool:
        """Every sample ran, was stable and settled, and kept these margins: the gains hold
        across the spread."""
        w = self.worst()
        return (not self.interrupted and len(self.results) == self.samples
                and w["unstable"] == 0 and w["unsettled"] == 0
                and w["pm_deg"] is not None and w["pm_deg"] >= min_pm_deg
                and (w["gm_db"] is None or w["gm_db"] >= min_gm_db))  # None: no phase crossover

    def as_dict(self) -> dict:
        return {
            "plant": self.label,
            "gains": self.pid.as_dict() | {"rule": self.pid.method},
            "tolerance": {k: v for k, v in self.tolerance.items()},
            "seed": self.seed,
            "samples": self.samples,
            "ran": len(self.results),
            "failed": len(self.failed),
            "failures": [{"index": i, "error": e} for i, e in self.failed],
            "interrupted": self.interrupted,
            "executor": self.executor,
            "wall_s": self.wall_s,
            **self.percentiles(),
            "worst": self.worst(),
        }


def spread(drive, pid, *, samples: int, tolerance: dict[str, float], t_end_s: float,
           emulator: Callable, step_counts: float = 200.0, seed: int | None = 0,
           executor: str | batch.Pool | None = "local", label: str = "",
           progress: bool | None = None) -> Spread:
    """Run `samples` perturbed lockstep steps of pid (and the nominal drive's, apart) through
    the batch runner and reduce them to a Spread."""
    if samples < 1:
        raise UsageError(f"--samples must be >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    factors = draw_factors(tolerance, samples, rng)
    cases = [Sample(i, f, perturbed(drive, f), pid, step_counts, t_end_s)
             for i, f in enumerate(factors)]
    cases.append(Sample(samples, Factors(), drive, pid, step_counts, t_end_s))  # the nominal
    out = batch.run_batch(functools.partial(run_sample, emulator), cases, executor,
                          progress=progress)
    nominal = next((r for r in out.results if r.index == samples), None)
    rest = [r for r in out.results if r.index < samples]
    return Spread(
        label=label, pid=pid, tolerance=tolerance, samples=samples,
        results=[r.value for r in rest if r.ok],
        failed=[(r.index, r.error) for r in rest if not r.ok],
        nominal=nominal.value if nominal is not None and nominal.ok else None,
        nominal_error=nominal.error if nominal is not None else "",
        executor=out.executor, wall_s=out.wall_s, interrupted=out.interrupted, seed=seed,
        step_counts=step_counts,
    )


# -- output --------------------------------------------------------------------------------------

CSV_COLUMNS = ("index", *(f"factor_{f}" for f in FACTORS), *METRICS, *FLAGS, "error")


def write_csv(s: Spread, path: Path) -> Path:
    """One row per sample: its factors, its figures, or its error."""
    rows = {r.index: r for r in s.results}
    errors = dict(s.failed)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for i in sorted(rows.keys() | errors.keys()):
            r = rows.get(i)
            if r is None:
                w.writerow([i, *[""] * (len(CSV_COLUMNS) - 2), errors[i]])
                continue
            w.writerow([i, *(f"{getattr(r.factors, f):.6g}" for f in FACTORS),
                        *(f"{getattr(r, m):.6g}" for m in METRICS),
                        *(int(getattr(r, f)) for f in FLAGS), ""])
    return path


def write_report(s: Spread, out_dir: Path) -> list[Path]:
    """samples.csv, steps.png (every sample's step, the nominal one bold), histograms.png
    (rise, overshoot, settling, phase margin) and montecarlo.md in out_dir."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [write_csv(s, out_dir / "samples.csv")]

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in s.results:
        ax.plot(r.t * 1e3, r.y, color="tab:blue", lw=0.6, alpha=0.25)
    if s.nominal is not None:
        ax.plot(s.nominal.t * 1e3, s.nominal.y, color="black", lw=1.6, label="nominal drive")
        ax.legend()
    ax.axhline(s.step_counts, color="gray", lw=0.8, ls="--")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("position (counts)")
    ax.set_title(f"{len(s.results)} perturbed plants, {tolerance_text(s.tolerance)}")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "steps.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    panels = (("rise_s", 1e3, "rise time (ms)"), ("overshoot_pct", 1, "overshoot (%)"),
              ("settling_s", 1e3, "settling time, 2 % (ms)"), ("pm_deg", 1, "phase margin (deg)"))
    fig, axes = plt.subplots(2, 2, figsize=(8, 5.5))
    for ax, (name, scale, title) in zip(axes.flat, panels, strict=True):
        v = s.values(name)
        v = v[np.isfinite(v)] * scale
        if v.size:
            ax.hist(v, bins=min(30, max(5, v.size // 5)), color="tab:blue", alpha=0.8)
        if s.nominal is not None:
            ax.axvline(getattr(s.nominal, name) * scale, color="black", lw=1.4)
        ax.set_title(title)
    fig.tight_layout()
    paths.append(out_dir / "histograms.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    paths.append(out_dir / "montecarlo.md")
    paths[-1].write_text(summary_markdown(s))
    return paths


def summary_markdown(s: Spread) -> str:
    p = s.percentiles()
    lines = [
        f"# Monte Carlo: {s.label}",
        "",
        f"Gains {s.pid.method}: Kp {s.pid.kp:.4g}, Ki {s.pid.ki:.4g}, Kd {s.pid.kd:.4g}; step "
        f"{s.step_counts:g} counts; tolerance {tolerance_text(s.tolerance)}; seed {s.seed}.",
        f"{s.samples} samples, {len(s.failed)} failed, on {s.executor} in {s.wall_s:.1f} s; "
        f"stable {p['stable_fraction']}, settled {p['settled_fraction']} (fractions).",
        "",
        "| metric | p5 | p50 | p95 | min | max |",
        "|---|---|---|---|---|---|",
    ]
    for name in METRICS:
        row = [("-" if p[name][k] is None else f"{p[name][k]:.4g}")
               for k in ("p5", "p50", "p95", "min", "max")]
        lines.append(f"| {name} | " + " | ".join(row) + " |")
    lines += ["", "![steps](steps.png)", "", "![histograms](histograms.png)", ""]
    for i, e in s.failed:
        lines.append(f"- sample {i} failed: {e}")
    return "\n".join(lines) + "\n"


# -- tune --robust -------------------------------------------------------------------------------


# A design holds only with margins left on every plant of the spread: the classical lower ends of
# the ranges Astrom & Murray give as reasonable (Feedback Systems: phase margin 30-60 deg, gain
# margin 2-5, i.e. 6-14 dB). Without them a design that is barely stable everywhere (ZN's
# ultimate-gain rule: a few degrees) would be picked for its fast settling.
MIN_PM_DEG = 30.0
MIN_GM_DB = 6.0


@dataclass(frozen=True)
class RobustSpec:
    """What `hilbridge tune --robust` checks each design against."""

    emulator: Callable
    samples: int = 100
    tolerance: dict = field(default_factory=lambda: dict(DEFAULT_TOLERANCE))
    seed: int | None = 0
    executor: str | None = "local"
    min_pm_deg: float = MIN_PM_DEG
    min_gm_db: float = MIN_GM_DB


@dataclass
class RobustPick:
    """Each design's spread and the pick: among the designs that hold across the spread (every
    sample ran, was stable and settled, with phase margin >= min_pm_deg and gain margin >=
    min_gm_db), the one with the shortest worst-case settling time (then the smallest worst-case
    overshoot); None when none holds."""

    spreads: dict[str, Spread]
    method: str | None
    min_pm_deg: float = MIN_PM_DEG
    min_gm_db: float = MIN_GM_DB

    def holds(self, method: str) -> bool:
        return self.spreads[method].holds(self.min_pm_deg, self.min_gm_db)

    @property
    def worst(self) -> dict | None:
        return None if self.method is None else self.spreads[self.method].worst()

    def as_dict(self) -> dict:
        any_spread = next(iter(self.spreads.values()), None)
        return {
            "samples": any_spread.samples if any_spread else 0,
            "tolerance": any_spread.tolerance if any_spread else {},
            "min_pm_deg": self.min_pm_deg,
            "min_gm_db": self.min_gm_db,
            "methods": {m: s.worst() | {"holds": self.holds(m)} for m, s in self.spreads.items()},
            "pick": self.method,
            "worst": self.worst,
        }


def pick_robust(spreads: dict[str, Spread], min_pm_deg: float = MIN_PM_DEG,
                min_gm_db: float = MIN_GM_DB) -> RobustPick:
    holding = [(s.worst()["settling_s"], s.worst()["overshoot_pct"], m)
               for m, s in spreads.items() if s.holds(min_pm_deg, min_gm_db)]
    return RobustPick(spreads, min(holding)[2] if holding else None, min_pm_deg, min_gm_db)


def robust_check(drive, results, spec: RobustSpec, step_counts: float, label: str,
                 progress: bool | None = None) -> RobustPick:
    """Each designed method's gains (host.tuning.methods.MethodResult) over one spread of
    perturbed drives, on one pool; the same seed, so every design meets the same plants."""
    spreads = {}
    with batch.open_pool(spec.executor) as pool:
        for r in results:
            if r.pid is None:
                continue
            spreads[r.method] = spread(
                drive, r.pid, samples=spec.samples, tolerance=spec.tolerance,
                t_end_s=float(r.response.t[-1]), emulator=spec.emulator, step_counts=step_counts,
                seed=spec.seed, executor=pool, label=f"{label}, {r.method}", progress=progress)
            if spreads[r.method].interrupted:
                break
    return pick_robust(spreads, spec.min_pm_deg, spec.min_gm_db)
