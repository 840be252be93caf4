"""The Bees study: host.studies.bees beside scipy.optimize.differential_evolution and the
`bees-algorithm` package (a reference implementation of the same algorithm, the bench/test
extra), on one problem, in one run, with one evaluation budget.

    from host.studies.optimisers import compare
    runs = compare(get_problem("rastrigin", 3), budget=20_000, seed=1, executor="local")
    [(r.name, r.f_best, r.evaluations, r.wall_s) for r in runs]

The Bees Algorithm and differential evolution evaluate each cycle / generation as one batch
through host.studies.batch (differential_evolution's `workers` takes a map-like callable: the
batch runner is one, with updating='deferred' as that needs). The reference package evaluates
one point at a time in this process (its own executor hook parallelises per site, not per
batch), so its wall time is a serial one. Each is stopped before it would exceed the budget:
differential evolution at maxiter = budget // (popsize x dim) - 1 generations with tol = 0 (no
early stop: every optimiser spends the budget) and polish=False (its L-BFGS-B polish would
spend evaluations outside the count); the reference at the last whole iteration that fits.
"""

from __future__ import annotations

import math
import time

import numpy as np

from host.studies import batch
from host.studies.bees import BatchEvaluator, BeesParameters, OptimiseResult, minimise
from host.studies.problems import Problem

OPTIMISERS = ("bees", "differential_evolution", "bees_algorithm")
DE_POPSIZE = 15  # scipy's default: a population of 15 x dim


class _Mapper:
    """The map-like callable differential_evolution's `workers` takes, through a batch."""

    def __init__(self, evaluator: BatchEvaluator):
        self.evaluator = evaluator

    def __call__(self, func, iterable):
        # func is scipy's wrapper of problem.fn; the evaluator calls problem.fn itself, counted
        return list(self.evaluator(list(iterable)))


def differential_evolution(problem: Problem, budget: int, seed: int | None, pool: batch.Pool,
                           progress: bool | None = False) -> OptimiseResult:
    """scipy's DE (best1bin, popsize 15, its defaults otherwise) within `budget` evaluations;
    not run (OptimiseResult.error) when that is less than two generations."""
    from scipy.optimize import differential_evolution as de

    generations = budget // (DE_POPSIZE * problem.dim) - 1
    if generations < 1:
        return OptimiseResult("differential_evolution", None, math.inf, 0, 0.0,
                              error=f"not run: a budget of {budget} is less than two "
                                    f"generations of {DE_POPSIZE * problem.dim}")
    ev = BatchEvaluator(problem, pool, progress)
    t0 = time.perf_counter()
    de(problem.fn, list(zip(problem.lower, problem.upper, strict=True)), maxiter=generations,
       popsize=DE_POPSIZE, tol=0.0, polish=False, rng=np.random.default_rng(seed),
       updating="deferred", workers=_Mapper(ev))
    return ev.result("differential_evolution", time.perf_counter() - t0)


class _Counted:
    """problem.fn, counted, with the best point and history the others keep."""

    def __init__(self, fn):
        self.fn = fn
        self.evaluations = 0
        self.f_best = math.inf
        self.x_best = None

    def __call__(self, x):
        self.evaluations += 1
        f = float(self.fn(x))
        if f < self.f_best:
            self.f_best, self.x_best = f, np.array(x, dtype=float)
        return f


def reference_bees(problem: Problem, budget: int, seed: int | None,
                   params: BeesParameters | None = None) -> OptimiseResult:
    """The bees-algorithm package with the same parameters (its ns counts global scouts only:
    ns - nb here; its shrink_factor is the fraction lost, 1 - shrink here; its initial patch is
    the whole box, as ngh = 1 here)."""
    try:
        from bees_algorithm import BeesAlgorithm
        from bees_algorithm import BeesParameters as RefParameters
    except ImportError:
        return OptimiseResult("bees_algorithm", None, math.nan, 0, 0.0,
                              error="not installed (pip install 'hilbridge[bench]')")
    p = BeesParameters() if params is None else params
    ref = RefParameters(n_scouts=p.ns - p.nb, n_sites=p.nb, n_elite_sites=p.ne,
                        n_foragers_site=p.nrb, n_foragers_elite=p.nre, stagnation_limit=p.stlim,
                        shrink_factor=1.0 - p.shrink)
    counted = _Counted(problem.fn)
    history = []
    t0 = time.perf_counter()
    algorithm = BeesAlgorithm(counted, (problem.lower, problem.upper), ref,
                              direction="minimize", seed=seed)  # evaluates its first scouts
    history.append((counted.evaluations, counted.f_best))
    while counted.evaluations + ref.evaluations_per_iteration <= budget:
        algorithm.step()
        history.append((counted.evaluations, counted.f_best))
    return OptimiseResult("bees_algorithm", counted.x_best, counted.f_best, counted.evaluations,
                          time.perf_counter() - t0, history)


def compare(problem: Problem, budget: int, seed: int | None = 0,
            executor: str | batch.Pool | None = "local", params: BeesParameters | None = None,
            progress: bool | None = False) -> list[OptimiseResult]:
    """The three optimisers (OPTIMISERS) on problem, the same budget and seed, one pool."""
    with batch.open_pool(executor) as pool:
        runs = [minimise(problem, budget, params, seed, pool, progress)]
        if not runs[0].interrupted:
            runs.append(differential_evolution(problem, budget, seed, pool, progress))
        if not runs[-1].interrupted:
            runs.append(reference_bees(problem, budget, seed, params))
    return runs


PLOT_FLOOR = 1e-12  # the convergence plot's log axis stops here (an exact 0 has no log)


def convergence_figure(entries: list[tuple[Problem, list[OptimiseResult]]], path):
    """Best objective so far against evaluations, one line per optimiser and one panel per
    problem (seed 001 Fig. 5's convergence graph: a panel per trajectory function), on a log axis
    floored at PLOT_FLOOR where the objective is >= 0 (every problem here: a test function's
    minimum is 0, eq. 20 is an integral of squares), else a linear one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(entries), figsize=(6.2 * len(entries), 4.2), squeeze=False)
    for ax, (problem, runs) in zip(axes[0], entries, strict=True):
        curves = [(r, *np.array(r.history, dtype=float).T) for r in runs if r.history]
        log = all(np.all(f[np.isfinite(f)] >= 0) for _, _, f in curves)
        for r, n, f in curves:
            ax.step(n, np.maximum(f, PLOT_FLOOR) if log else f, where="post",
                    label=f"{r.name} (best {r.f_best:.4g})")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best objective so far" + (f" (floor {PLOT_FLOOR:g})" if log else ""))
        ax.set_title(f"{problem.name}, {problem.dim} variables")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
