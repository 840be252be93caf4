"""`hilbridge study energy`: seed 001's Table 5 and Fig. 7-8 here: the energy the step, sinusoidal
and sigmoid functions cost on the 12-point path with their optimised impedance gains, mechanical
(Int sum |tau qdot| dt) and electrical (Int sum V i dt), and each one's saving against the step
(host.studies.energy); with --wire, one function also on the emulated firmware in Current mode,
over its wire, beside the model's run.

    hilbridge study energy --gains bees.json --report out/      # the gains a Bees study found
    hilbridge study energy --gains bees --iterations 100         # run the Bees Algorithm first
    hilbridge study energy --gains table4 --wire sinusoidal --json

--gains: table4 (seed 001's Table 4 gains, the default: its Bees result), bees (the Bees
Algorithm here, --iterations cycles per function on --executor; host.studies.seed001), or FILE,
the --json of `hilbridge study bees` (each function's best Bees point). The model runs go
through the batch runner on --executor. --wire F runs function F over the wire (about real
time: 50 s for the whole path; --wire-segments N runs its first N segments).

Prints the table (objective, k, b, i, energies, savings) beside Table 5; --json {"functions":
{F: {"objective", "k", "b", "i", "energy_mech_j", "energy_elec_j", "saving_pct",
"saving_elec_pct", ...}}, "wire": {...}, "seed001_table5": ...}; --csv FILE the table;
--report DIR power.png (Fig. 7), power_f2_f3.png (Fig. 8), wire_power.png, energy.csv,
energy.md. Exit status 1 when a run went unstable or failed.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from host.cli.options import positive
from host.cli.study_options import EXECUTOR_OPTIONS
from host.errors import HilbridgeError, UsageError
from host.studies.seed001 import TRAJECTORIES

DEFAULT_ITERATIONS = 100

OPTIONS = (
    (("--gains",), {"default": "table4", "metavar": "table4|bees|FILE",
                    "help": "where the gains come from (default table4: seed 001's Table 4)"}),
    (("--iterations",), {"type": positive(int, at_most=1_000_000), "default": DEFAULT_ITERATIONS,
                         "metavar": "N", "help": "with --gains bees: Bees cycles per function "
                                                 f"(default {DEFAULT_ITERATIONS})"}),
    (("--wire",), {"choices": TRAJECTORIES, "metavar": "F",
                   "help": "also run function F on the emulated firmware over the wire"}),
    (("--wire-segments",), {"type": positive(int, at_most=12), "metavar": "N",
                            "help": "with --wire: the path's first N segments (default all 12)"}),
    *EXECUTOR_OPTIONS,
    (("--csv",), {"metavar": "FILE", "type": Path, "help": "write the table to FILE"}),
)


@dataclass
class EnergyStudy:
    gains_from: str
    runs: dict  # function -> EnergyRun (model)
    failed: dict  # function -> error
    executor: str
    wall_s: float
    wire: object | None = None
    wire_model: object | None = None  # the model's run of the wire's case and segments
    wire_error: str = ""
    written: list[Path] = field(default_factory=list)

    def table(self) -> dict:
        from host.studies.energy import savings

        mech = savings({f: r.energy_mech_j for f, r in self.runs.items()})
        elec = savings({f: r.energy_elec_j for f, r in self.runs.items()})
        out = {}
        for f, r in self.runs.items():
            d = r.as_dict()
            d.pop("source")
            out[f] = d | {"saving_pct": mech[f], "saving_elec_pct": elec[f]}
        return out

    @property
    def figures(self) -> dict:
        from host.studies import seed001

        table = self.table()
        out = {"study": "energy", "gains_from": self.gains_from, "executor": self.executor,
               "wall_s": self.wall_s, "functions": table,
               "failed": self.failed, "seed001_table5": seed001.TABLE5}
        if len(table) == len(TRAJECTORIES):
            out["ranking_mech"] = seed001.ranking({f: d["energy_mech_j"]
                                                   for f, d in table.items()})
            out["ranking_elec"] = seed001.ranking({f: d["energy_elec_j"]
                                                   for f, d in table.items()})
            out["seed_ranking"] = seed001.ranking({f: t["energy_j"]
                                                   for f, t in seed001.TABLE5.items()})
        if self.wire is not None:
            out["wire"] = {"function": self.wire.case.trajectory, **self.wire.as_dict(),
                           "model": self.wire_model.as_dict()}
        if self.wire_error:
            out["wire_error"] = self.wire_error
        return out

    @property
    def ok(self) -> bool:
        return not self.failed and not self.wire_error

    def lines(self) -> list[str]:
        from host.studies import seed001

        out = [f"energy on the 12-point path, gains from {self.gains_from}, model runs on "
               f"{self.executor}, {self.wall_s:.1f} s",
               f"{'function':<11} {'objective':>9} {'k':>7} {'b':>6} {'i':>6} "
               f"{'E mech J':>9} {'saving':>7} {'E elec J':>9} {'saving':>7}   "
               f"{'seed J':>8} {'saving':>7}"]

        def pct(v):
            return "-" if v is None else f"{v:.2f}%"

        for f, d in self.table().items():
            t = seed001.TABLE5[f]
            out.append(f"{f:<11} {d['objective']:>9.4g} {d['k']:>7.2f} {d['b']:>6.2f} "
                       f"{d['i']:>6.2f} {d['energy_mech_j']:>9.4g} {pct(d['saving_pct']):>7} "
                       f"{d['energy_elec_j']:>9.4g} {pct(d['saving_elec_pct']):>7}   "
                       f"{t['energy_j']:>8.2f} {pct(t['saving_pct']):>7}")
        fig = self.figures
        if "ranking_mech" in fig:
            out.append(f"ranking (most energy first): mechanical {', '.join(fig['ranking_mech'])}"
                       f"; electrical {', '.join(fig['ranking_elec'])}; seed 001 "
                       f"{', '.join(fig['seed_ranking'])}")
        if self.wire is not None:
            w, m = self.wire, self.wire_model
            out.append(f"over the wire ({w.case.trajectory}, {w.duration_s:.0f} s of the path, "
                       f"emulated firmware in Current mode, lockstep, "
                       f"{w.loop['rate_hz']:g} Hz, {w.loop['late']} periods late): objective "
                       f"{w.objective_m2_s:.4g} (model {m.objective_m2_s:.4g}), E mech "
                       f"{w.energy_mech_j:.4g} J (model {m.energy_mech_j:.4g}), E elec "
                       f"{w.energy_elec_j:.4g} J (model {m.energy_elec_j:.4g})")
        out += [f"error: {f}: {e}" for f, e in self.failed.items()]
        if self.wire_error:
            out.append(f"error: over the wire: {self.wire_error}")
        out += [f"wrote {p}" for p in self.written]
        return out

    def write_report(self, directory: Path) -> list[Path]:
        from host.studies.energy import power_figure

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        runs = list(self.runs.values())
        paths = []
        if runs:
            paths.append(power_figure(runs, directory / "power.png",
                                      "power along the 12-point path (seed 001 Fig. 7)"))
            smooth = [r for r in runs if r.case.trajectory != "step"]
            if smooth:
                paths.append(power_figure(smooth, directory / "power_f2_f3.png",
                                          "sinusoidal and sigmoid (seed 001 Fig. 8)"))
        if self.wire is not None:
            paths.append(power_figure([self.wire_model, self.wire], directory / "wire_power.png",
                                      "the model and the emulated firmware over the wire"))
        paths.append(write_csv(self, directory / "energy.csv"))
        md = directory / "energy.md"
        md.write_text("# Energy study\n\n```\n" + "\n".join(self.lines()) + "\n```\n\n"
                      + "".join(f"![{p.stem}]({p.name})\n\n" for p in paths
                                if p.suffix == ".png"))
        return [*paths, md]


def write_csv(study: EnergyStudy, path: Path) -> Path:
    keys = ("objective", "k", "b", "i", "energy_mech_j", "energy_elec_j", "saving_pct",
            "saving_elec_pct", "peak_power_mech_w", "peak_power_elec_w")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["function", *keys])
        for fn, d in study.table().items():
            w.writerow([fn, *("" if d[k] is None else f"{d[k]:.9g}" for k in keys)])
    return path


def _gains_from_file(path: Path) -> dict[str, tuple]:
    """Each function's best Bees point in a `hilbridge study bees --json` file."""
    try:
        data = json.loads(path.read_text())
        problems = data["problems"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"--gains {path}: not the --json of `hilbridge study bees` "
                         f"({type(exc).__name__}: {exc})") from None
    out = {}
    for f in TRAJECTORIES:
        entry = problems.get(f"seed001-{f}")
        x = entry and entry["optimisers"].get("bees", {}).get("best_x")
        if x is not None:
            out[f] = tuple(float(v) for v in x)
    if not out:
        raise UsageError(f"--gains {path}: no seed001 function's Bees result in it")
    return out


def _bees_gains(iterations: int, seed: int, pool) -> dict[str, tuple]:
    from host.studies import bees, seed001

    params = bees.BeesParameters()
    budget = params.ns + iterations * params.evaluations_per_cycle
    out = {}
    for f in TRAJECTORIES:
        r = bees.minimise(seed001.seed001_problem(f), budget, params, seed, pool, progress=None)
        if r.x_best is None or r.interrupted:
            raise UsageError(f"the Bees Algorithm found no gains for {f}")
        out[f] = tuple(float(v) for v in r.x_best)
    return out


def _gains(spec: str, iterations: int, seed: int, pool) -> tuple[str, dict]:
    from host.studies import seed001

    if spec == "table4":
        return "seed 001 Table 4", {f: (t["k"], t["b"], t["i"])
                                    for f, t in seed001.TABLE4.items()}
    if spec == "bees":
        return (f"the Bees Algorithm, {iterations} cycles, seed {seed}",
                _bees_gains(iterations, seed, pool))
    return str(spec), _gains_from_file(Path(spec))


def run(*, gains: str = "table4", iterations: int = DEFAULT_ITERATIONS, wire: str | None = None,
        wire_segments: int | None = None, executor: str = "local", seed: int = 0,
        csv: Path | None = None) -> EnergyStudy:
    """The study as `hilbridge study energy` runs it."""
    from host.studies import batch, energy

    if wire_segments is not None and wire is None:
        raise UsageError("--wire-segments needs --wire F")
    t0 = time.perf_counter()
    with batch.open_pool(executor) as pool:
        label, chosen = _gains(gains, iterations, seed, pool)
        if wire is not None and wire not in chosen:
            raise UsageError(f"--wire {wire}: the gains give none for {wire}")
        # (case, segments): every function's whole path, and the wire's part of it apart
        cases = [(energy.EnergyCase(f, chosen[f]), None) for f in TRAJECTORIES if f in chosen]
        if wire_segments is not None:
            cases.append((energy.EnergyCase(wire, chosen[wire]), wire_segments))
        out = batch.run_batch(_model_case, cases, pool, progress=None)
        executor_label = pool.label
    values = {r.index: r.value for r in out.results if r.ok}
    errors = {r.index: r.error for r in out.results if not r.ok}
    runs, failed = {}, {}
    for i, (c, segments) in enumerate(cases):
        if segments is None and i in values:
            runs[c.trajectory] = values[i]
        elif segments is None:
            failed[c.trajectory] = errors.get(i, "not run (interrupted)")
    study = EnergyStudy(label, runs, failed, executor_label, 0.0)
    if wire is not None:
        study.wire_model = values.get(len(cases) - 1) if wire_segments else runs.get(wire)
        if study.wire_model is None:
            study.wire_error = "the model's run of the same case failed"
        else:
            try:
                study.wire = energy.wire_energy(energy.EnergyCase(wire, chosen[wire]),
                                                wire_segments)
            except HilbridgeError as exc:  # reported beside the model's run, not lost
                study.wire_error = f"{type(exc).__name__}: {exc}"
    study.wall_s = time.perf_counter() - t0
    if csv is not None:
        study.written.append(write_csv(study, csv))
    return study


def _model_case(item):
    """(case, segments) -> the model's EnergyRun (a batch case)."""
    from host.studies import energy

    case, segments = item
    return energy.model_energy(case, segments)


__all__ = ["OPTIONS", "EnergyStudy", "run", "write_csv"]
