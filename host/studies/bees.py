"""The Bees Algorithm (Pham et al. 2005; the standard version of Pham & Castellani, "The Bees
Algorithm: modelling foraging behaviour to solve continuous optimization problems", Proc. IMechE
Part C 223 (2009) 2919-2938, and "Benchmarking and comparison of nature-inspired population-based
continuous optimisation algorithms", Soft Computing 18 (2014) 871-903), minimising f over a box,
each cycle's candidates evaluated as one batch through host.studies.batch.

    from host.studies.bees import BeesParameters, minimise
    result = minimise(problem, budget=20_000, seed=1, executor="local")
    result.f_best, result.x_best, result.evaluations, result.history

One cycle (what seed 001 calls an iteration, section 4 and Table 4: 1000 of them):
- the nb best sites of the last cycle are *selected*; the ne best of those are *elite*;
- recruitment: nre foragers on each elite site, nrb (<= nre) on each other selected site, drawn
  uniformly in the site's *flower patch*, a box of edge ngh x (upper - lower) centred on the site
  and clipped to the search box;
- local search: a site moves to its best forager when that forager is better (its stagnation
  count restarts, its patch stays as it is); otherwise *neighbourhood shrinking*: its patch edge
  is multiplied by `shrink` and its stagnation count grows;
- *site abandonment*: a site that has not improved for stlim cycles is given up (the best solution
  found so far is kept apart, whatever happens to its site) and replaced by a random scout;
- global search: ns - nb scouts land at random in the whole box;
- the new sites are the nb best of the surviving sites, the replacements and the scouts.
Evaluations per cycle: ne nre + (nb - ne) nrb + (ns - nb) (a replacement scout costs 1 instead of
its site's foragers). The first cycle is ns random scouts.

The parameters (seed 001 names "The Bees Algorithm" with its parameters in Table 3, which the
extraction lost) are chosen in BeesParameters below; docs/studies.md says why.

Everything random is drawn here, in the calling process, from one numpy Generator seeded by
`seed`; the batch only evaluates. So the same seed gives the same search on any executor. A
candidate whose evaluation raises, or returns NaN or -inf, counts as +inf (it can never be
selected); the result counts them and keeps the first error. +inf itself is a value (a run that
went unstable), not a failure.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from host.studies import batch
from host.studies.problems import Problem


@dataclass(frozen=True)
class BeesParameters:
    """The standard Bees Algorithm's parameters (Pham & Castellani 2009's names).

    ns: scouts per cycle, the population (nb selected sites + ns - nb global scouts)
    nb: selected (best) sites; ne: elite sites among them
    nre: foragers recruited per elite site; nrb: per other selected site
    ngh: initial flower-patch edge, a fraction of each variable's range (1: the whole box)
    shrink: factor on a patch's edge after a cycle in which no forager improved its site
    stlim: stagnation cycles after which a site is abandoned
    """

    ns: int = 10
    nb: int = 5
    ne: int = 2
    nre: int = 10
    nrb: int = 5
    ngh: float = 1.0
    shrink: float = 0.8
    stlim: int = 10

    def __post_init__(self):
        if not 1 <= self.ne <= self.nb <= self.ns:
            raise ValueError(f"need 1 <= ne <= nb <= ns, got ne={self.ne}, nb={self.nb}, "
                             f"ns={self.ns}")
        if not 1 <= self.nrb <= self.nre:
            raise ValueError(f"need 1 <= nrb <= nre, got nrb={self.nrb}, nre={self.nre}")
        if not 0.0 < self.ngh <= 1.0:
            raise ValueError(f"ngh must be in (0, 1], got {self.ngh}")
        if not 0.0 < self.shrink < 1.0:
            raise ValueError(f"shrink must be in (0, 1), got {self.shrink}")
        if self.stlim < 1:
            raise ValueError(f"stlim must be >= 1, got {self.stlim}")

    @property
    def evaluations_per_cycle(self) -> int:
        """ne nre + (nb - ne) nrb + (ns - nb), with no site abandoned."""
        return self.ne * self.nre + (self.nb - self.ne) * self.nrb + self.ns - self.nb


@dataclass(frozen=True)
class Candidate:
    """One point to evaluate (a batch case)."""

    x: np.ndarray


def evaluate(fn, candidate: Candidate) -> float:
    """fn(x): a number or +inf (worse than any, e.g. an unstable run); refused when NaN or -inf
    (the search could not rank it)."""
    f = float(fn(candidate.x))
    if math.isnan(f) or f == -math.inf:
        raise ValueError(f"the objective returned {f} at x = {candidate.x.tolist()}")
    return f


@dataclass
class Site:
    x: np.ndarray
    f: float
    ngh: float
    stagnation: int = 0


@dataclass
class OptimiseResult:
    """What an optimiser found within its budget, and how it got there: history holds
    (evaluations so far, best objective so far) after each batch (seed 001 Fig. 5)."""

    name: str
    x_best: np.ndarray | None
    f_best: float
    evaluations: int
    wall_s: float
    history: list[tuple[int, float]] = field(default_factory=list)
    failed: int = 0  # evaluations that raised or returned a non-finite value
    first_error: str = ""
    interrupted: bool = False
    error: str = ""  # why the optimiser gave no result at all

    def as_dict(self) -> dict:
        out = {
            "best_objective": self.f_best,
            "best_x": None if self.x_best is None else self.x_best.tolist(),
            "evaluations": self.evaluations,
            "wall_s": self.wall_s,
            "failed_evaluations": self.failed,
        }
        if self.first_error:
            out["first_error"] = self.first_error
        if self.interrupted:
            out["interrupted"] = True
        if self.error:
            out["error"] = self.error
        return out


class BatchEvaluator:
    """Evaluates a list of points through the batch runner and keeps the tally: evaluations,
    failures, the best point so far and its history. Shared by every optimiser of a study, so
    they are counted alike."""

    def __init__(self, problem: Problem, pool: batch.Pool, progress: bool | None = False):
        self.problem = problem
        self.pool = pool
        self.progress = progress
        self.fn = functools.partial(evaluate, problem.fn)
        self.evaluations = 0
        self.failed = 0
        self.first_error = ""
        self.x_best: np.ndarray | None = None
        self.f_best = math.inf
        self.history: list[tuple[int, float]] = []
        self.interrupted = False

    def __call__(self, points) -> np.ndarray:
        """f at each point (+inf where the evaluation failed), in order. After an interrupted
        batch, the points that did not run are +inf too and `interrupted` is set."""
        cases = [Candidate(np.asarray(x, dtype=float)) for x in points]
        out = batch.run_batch(self.fn, cases, self.pool,
                              chunk_size=batch.even_chunks(len(cases), self.pool.workers),
                              progress=self.progress)
        f = np.full(len(cases), math.inf)
        for r in out.results:
            if r.ok:
                f[r.index] = r.value
            else:
                self.failed += 1
                self.first_error = self.first_error or r.error
        self.evaluations += len(out.results)
        if f.size and f.min() < self.f_best:
            i = int(np.argmin(f))
            self.f_best, self.x_best = float(f[i]), cases[i].x.copy()
        self.history.append((self.evaluations, self.f_best))
        self.interrupted = self.interrupted or out.interrupted
        return f

    def result(self, name: str, wall_s: float) -> OptimiseResult:
        return OptimiseResult(name, self.x_best, self.f_best, self.evaluations, wall_s,
                              list(self.history), self.failed, self.first_error,
                              self.interrupted)


def _uniform(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(lo, hi, size=(n, lo.size))


def _patch(rng, site: Site, n: int, lower, upper) -> np.ndarray:
    """n foragers uniform in the site's flower patch (edge ngh x range), clipped to the box."""
    half = 0.5 * site.ngh * (upper - lower)
    return np.clip(_uniform(rng, site.x - half, site.x + half, n), lower, upper)


def _rank(sites: list[Site]) -> list[Site]:
    return sorted(sites, key=lambda s: s.f)  # stable: ties keep their order


def minimise(
    problem: Problem,
    budget: int,
    params: BeesParameters | None = None,
    seed: int | None = 0,
    executor: str | batch.Pool | None = "serial",
    progress: bool | None = False,
) -> OptimiseResult:
    """Run the Bees Algorithm on problem until the next cycle would exceed `budget` evaluations
    (or Ctrl-C: the result so far, interrupted=True)."""
    p = BeesParameters() if params is None else params
    if budget < p.ns:
        raise ValueError(f"a budget of {budget} evaluations is less than one cycle's ns={p.ns} "
                         "scouts")
    rng = np.random.default_rng(seed)
    lower, upper = problem.lower, problem.upper
    t0 = time.perf_counter()
    with batch.open_pool(executor) as pool:
        ev = BatchEvaluator(problem, pool, progress)
        xs = _uniform(rng, lower, upper, p.ns)
        f = ev(xs)
        sites = _rank([Site(x, fx, p.ngh) for x, fx in zip(xs, f, strict=True)])[:p.nb]
        while not ev.interrupted:
            sites = _cycle(sites, p, rng, lower, upper, ev, budget - ev.evaluations)
            if sites is None:
                break
    return ev.result("bees", time.perf_counter() - t0)


def _cycle(sites, p: BeesParameters, rng, lower, upper, ev: BatchEvaluator, left: int):
    """One cycle on the ranked sites; the next cycle's ranked sites, or None when the cycle
    does not fit in the `left` evaluations."""
    groups = []  # (site or None for a replacement scout, its points)
    for rank, site in enumerate(sites):
        if site.stagnation >= p.stlim:  # abandoned: a random scout takes its place
            groups.append((None, _uniform(rng, lower, upper, 1)))
        else:
            n = p.nre if rank < p.ne else p.nrb
            groups.append((site, _patch(rng, site, n, lower, upper)))
    groups.append((None, _uniform(rng, lower, upper, p.ns - p.nb)))
    points = np.concatenate([pts for _, pts in groups])
    if len(points) > left:
        return None
    f = ev(points)
    out, start = [], 0
    for site, pts in groups:
        fs, start = f[start:start + len(pts)], start + len(pts)
        if site is None:  # scouts: new sites with a fresh patch
            out.extend(Site(x, fx, p.ngh) for x, fx in zip(pts, fs, strict=True))
            continue
        best = int(np.argmin(fs)) if fs.size else -1
        if best >= 0 and fs[best] < site.f:
            out.append(Site(pts[best], float(fs[best]), site.ngh))
        else:  # neighbourhood shrinking
            out.append(Site(site.x, site.f, site.ngh * p.shrink, site.stagnation + 1))
    return _rank(out)[:p.nb]
