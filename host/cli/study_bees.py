"""`hilbridge study bees`: the Bees Algorithm beside scipy's differential evolution and the
bees-algorithm package, with one evaluation budget and one seed (host.studies.optimisers), each
cycle's candidates evaluated as one batch on --executor. By default on seed 001's problem: eq. 20
over k, b, i for the step, sinusoidal and sigmoid functions (host.studies.seed001), against its
Table 4; or on a standard test function.

    hilbridge study bees --iterations 1000 --report out/          # seed 001 Table 4, Fig. 5
    hilbridge study bees --trajectory sinusoidal --iterations 30 --executor dask-local:2 --json
    hilbridge study bees --function rastrigin --dim 3 --csv bees.csv

--iterations N: N cycles of the Bees Algorithm (seed 001: 1000), a budget of ns + N x its
evaluations per cycle, which differential evolution and the reference spend too. Prints per
problem and optimiser the best objective, the evaluations spent and the wall time (for seed 001
also the initial objectives at k = 25, b = 3 and Table 4's figures); --json the same as
{"problems": {name: {"optimisers": {name: {"best_objective", "evaluations", "wall_s", "best_x",
...}}}}}; --csv FILE one row per problem and optimiser; --report DIR convergence.png (seed 001
Fig. 5), bees.md, bees.csv, convergence.csv. Exit status 1 when an evaluation failed, the run was
interrupted, or on seed 001 an objective is worse than Table 4's or the ranking differs.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

from host.cli.options import positive
from host.cli.study_options import EXECUTOR_OPTIONS
from host.errors import UsageError
from host.studies.problems import PROBLEMS
from host.studies.seed001 import ITERATIONS, TRAJECTORIES

SEED001 = "seed001"
DEFAULT_DIM = 3

OPTIONS = (
    (("--function",), {"choices": (SEED001, *sorted(PROBLEMS)), "default": SEED001,
                       "help": "the objective: seed001 (eq. 20 over k, b, i; default) or a "
                               "test function"}),
    (("--trajectory",), {"default": ",".join(TRAJECTORIES), "metavar": "F[,F...]",
                         "help": "seed001: the trajectory functions (default "
                                 f"{','.join(TRAJECTORIES)})"}),
    (("--dim",), {"type": positive(int, at_most=1000), "default": DEFAULT_DIM,
                  "help": f"a test function's variables (default {DEFAULT_DIM})"}),
    (("--iterations",), {"type": positive(int, at_most=10_000_000), "default": ITERATIONS,
                         "metavar": "N",
                         "help": f"Bees cycles; the budget of all three (default {ITERATIONS}, "
                                 "seed 001's)"}),
    *EXECUTOR_OPTIONS,
    (("--csv",), {"metavar": "FILE", "type": Path,
                  "help": "write one row per problem and optimiser to FILE"}),
)


@dataclass
class Entry:
    """One problem's runs; on seed 001 also the objective at the starting gains and at Table 4's
    gains on this path."""

    problem: object
    runs: list
    trajectory: str | None = None
    initial: float | None = None
    table4_here: float | None = None

    def best(self, name: str = "bees"):
        return next(r for r in self.runs if r.name == name)


@dataclass
class BeesStudy:
    function: str
    iterations: int
    budget: int
    seed: int
    executor: str
    entries: list[Entry]
    wall_s: float
    written: list[Path] = field(default_factory=list)

    @property
    def seed001(self) -> bool:
        return self.function == SEED001

    @property
    def interrupted(self) -> bool:
        return any(r.interrupted for e in self.entries for r in e.runs)

    @property
    def failures(self) -> list[str]:
        return [f"{e.problem.name}: {r.name}: {r.failed} evaluations failed, the first: "
                f"{r.first_error}" for e in self.entries for r in e.runs if r.failed]

    def goals(self) -> dict:
        """Seed 001: the Bees objective no worse than Table 4's per function, the same ranking."""
        from host.studies import seed001

        bees = {e.trajectory: e.best().f_best for e in self.entries}
        out = {f"{f}_objective_no_worse": bool(v <= seed001.TABLE4[f]["objective"])
               for f, v in bees.items()}
        if len(bees) == len(seed001.TRAJECTORIES):
            out["same_ranking"] = seed001.ranking(bees) == seed001.SEED_RANKING
        return out

    @property
    def figures(self) -> dict:
        from host.studies import seed001

        problems = {}
        for e in self.entries:
            d = {"optimisers": {r.name: r.as_dict() for r in e.runs}}
            if e.trajectory is not None:
                d.update(trajectory=e.trajectory, variables=list(e.problem.names),
                         initial_objective=e.initial, table4_gains_objective=e.table4_here,
                         seed001_table4=seed001.TABLE4[e.trajectory])
            problems[e.problem.name] = d
        out = {"study": "bees", "function": self.function, "iterations": self.iterations,
               "budget": self.budget, "seed": self.seed, "executor": self.executor,
               "wall_s": self.wall_s, "problems": problems}
        if self.seed001:
            check = seed001.initial_check({e.trajectory: e.initial for e in self.entries})
            goals = self.goals()
            out.update(initial_check=check,
                       initial_within_band=all(c["within_band"] for c in check.values()),
                       ranking=seed001.ranking({e.trajectory: e.best().f_best
                                                for e in self.entries}),
                       seed_ranking=seed001.SEED_RANKING, goals=goals,
                       goals_met=all(goals.values()))
        if self.interrupted:
            out["interrupted"] = True
        return out

    @property
    def ok(self) -> bool:
        if self.interrupted or self.failures:
            return False
        return all(self.goals().values()) if self.seed001 else True

    def lines(self) -> list[str]:
        out = [f"{self.function}: {self.iterations} Bees cycles, a budget of {self.budget} "
               f"evaluations per optimiser, seed {self.seed}, on {self.executor}, "
               f"{self.wall_s:.1f} s"]
        for e in self.entries:
            out.append("")
            out.append(f"{e.problem.name} ({', '.join(e.problem.names)} in "
                       + ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in
                                   zip(e.problem.lower, e.problem.upper, strict=True)) + ")")
            if e.trajectory is not None:
                out.append(self._seed_line(e))
            out.append(f"  {'optimiser':<24} {'best objective':>15} {'evaluations':>11} "
                       f"{'wall s':>8}  best {', '.join(e.problem.names)}")
            for r in e.runs:
                if r.error:
                    out.append(f"  {r.name:<24} {r.error}")
                    continue
                x = "-" if r.x_best is None else ", ".join(f"{v:.5g}" for v in r.x_best)
                out.append(f"  {r.name:<24} {r.f_best:>15.6g} {r.evaluations:>11} "
                           f"{r.wall_s:>8.2f}  {x}")
        if self.seed001:
            f = self.figures
            out.append("")
            out.append(f"ranking (largest objective first): {', '.join(f['ranking'])}; seed 001: "
                       f"{', '.join(f['seed_ranking'])}")
            out.append("goals: " + ", ".join(f"{k} {'yes' if v else 'NO'}"
                                             for k, v in f["goals"].items()))
        if self.interrupted:
            done = sum(r.evaluations for e in self.entries for r in e.runs)
            out.append(f"interrupted after {done} evaluations: the results so far")
        out += [f"error: {f}" for f in self.failures]
        out += [f"wrote {p}" for p in self.written]
        return out

    def _seed_line(self, e: Entry) -> str:
        from host.studies import seed001

        t = seed001.TABLE4[e.trajectory]
        band = seed001.initial_check({e.trajectory: e.initial})[e.trajectory]
        return (f"  initial objective (k 25, b 3, i {seed001.start_gains()[2]:g}) {e.initial:.4g} "
                f"m^2 s, seed {t['initial_objective']:g} ({band['ratio'] * 100:.1f} % of it, "
                f"{'within' if band['within_band'] else 'outside'} +-"
                f"{seed001.INITIAL_BAND * 100:.0f} %); Table 4: k {t['k']:g}, b {t['b']:g}, "
                f"i {t['i']:g} -> {t['objective']:g} (here {e.table4_here:.4g})")

    def write_report(self, directory: Path) -> list[Path]:
        from host.studies import optimisers

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = [optimisers.convergence_figure([(e.problem, e.runs) for e in self.entries],
                                               directory / "convergence.png"),
                 write_csv(self, directory / "bees.csv"),
                 _write_history(self, directory / "convergence.csv")]
        md = directory / "bees.md"
        md.write_text("# Bees study\n\n```\n" + "\n".join(self.lines()) + "\n```\n\n"
                      "![convergence](convergence.png)\n")
        return [*paths, md]


def write_csv(study: BeesStudy, path: Path) -> Path:
    """One row per problem and optimiser: its best objective, evaluations, wall time, point."""
    width = max(e.problem.dim for e in study.entries)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["problem", "optimiser", "best_objective", "evaluations", "wall_s",
                    "failed_evaluations", *(f"x{j + 1}" for j in range(width)), "error"])
        for e in study.entries:
            for r in e.runs:
                x = [] if r.x_best is None else [f"{v:.9g}" for v in r.x_best]
                w.writerow([e.problem.name, r.name, f"{r.f_best:.9g}", r.evaluations,
                            f"{r.wall_s:.3f}", r.failed, *x, *([""] * (width - len(x))),
                            r.error])
    return path


def _write_history(study: BeesStudy, path: Path) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["problem", "optimiser", "evaluations", "best_objective"])
        for e in study.entries:
            for r in e.runs:
                w.writerows([e.problem.name, r.name, n, f"{v:.9g}"] for n, v in r.history)
    return path


def _trajectories(text: str) -> list[str]:
    chosen = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in chosen if t not in TRAJECTORIES]
    if bad or not chosen:
        raise UsageError(f"--trajectory {text!r}: the functions are {', '.join(TRAJECTORIES)}")
    return list(dict.fromkeys(chosen))


def _seed_points(trajectories: list[str], pool) -> dict:
    """(starting gains, Table 4's gains) -> objective per function, as one batch."""
    import numpy as np

    from host.studies import batch, bees, seed001

    cases, keys = [], []
    for f in trajectories:
        t = seed001.TABLE4[f]
        for key, x in (("initial", seed001.start_gains()), ("table4", (t["k"], t["b"], t["i"]))):
            cases.append(bees.Candidate(np.asarray(x, dtype=float)))
            keys.append((f, key))
    fns = {f: seed001.seed001_problem(f).fn for f in trajectories}
    out = batch.run_batch(_at, [(fns[f], c) for (f, _), c in zip(keys, cases, strict=True)],
                          pool, progress=False)
    if out.failed or out.interrupted:
        first = out.failed[0].error if out.failed else "interrupted"
        raise UsageError(f"seed 001's starting point could not be evaluated: {first}")
    return dict(zip(keys, out.values, strict=True))


def _at(case) -> float:
    fn, candidate = case
    return float(fn(candidate.x))


def run(*, function: str = SEED001, trajectory: str = ",".join(TRAJECTORIES),
        dim: int = DEFAULT_DIM, iterations: int = ITERATIONS, executor: str = "local",
        seed: int = 0, csv: Path | None = None) -> BeesStudy:
    """The study as `hilbridge study bees` runs it."""
    from host.studies import batch, optimisers, seed001
    from host.studies.bees import BeesParameters
    from host.studies.problems import get_problem

    params = BeesParameters()
    budget = params.ns + iterations * params.evaluations_per_cycle
    t0 = time.perf_counter()
    with batch.open_pool(executor) as pool:
        if function == SEED001:
            chosen = _trajectories(trajectory)
            points = _seed_points(chosen, pool)
            entries = [Entry(seed001.seed001_problem(f), [], f, points[f, "initial"],
                             points[f, "table4"]) for f in chosen]
        else:
            entries = [Entry(get_problem(function, dim), [])]
        for e in entries:
            e.runs = optimisers.compare(e.problem, budget, seed, pool, params, progress=None)
            if any(r.interrupted for r in e.runs):
                break
        entries = [e for e in entries if e.runs]
        label = pool.label
    study = BeesStudy(function, iterations, budget, seed, label, entries,
                      time.perf_counter() - t0)
    if csv is not None:
        study.written.append(write_csv(study, csv))
    return study


__all__ = ["OPTIONS", "BeesStudy", "run", "write_csv"]
