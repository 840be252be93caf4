"""One entry point for every planner: plan(space, start, goal, planner=..., seed=...).

Planners (PLANNERS) and their parameters, with the defaults used when one is not given:
    rrt          step, goal_bias=0.1
    rrt-connect  step
    rrt-star     step, goal_bias=0.05, iterations=300
    prm          samples=400, k=10, lazy=True
    astar        cell_size=5 map cells, connections=8 (4, 8, 16 or a connection matrix)
step defaults to STEP_FRACTION of the space's box diagonal (28 map units on the 500 x 500 map,
0.42 rad in the seed arm's joint space). Every run has a time budget (time_budget_s, 5 s), a node
budget (max_nodes, 20000) and an iteration budget (max_iterations, 200000 samples); the first to
run out raises its BudgetExhausted with no path found. The random draws come from
numpy.random.default_rng(seed): the same seed, space and parameters give the same path.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable

import numpy as np

from host.arm.planning.astar import astar
from host.arm.planning.errors import Budget, PlanningInputError
from host.arm.planning.prm import prm
from host.arm.planning.result import PlanResult
from host.arm.planning.rrt import rrt, rrt_connect, rrt_star
from host.arm.planning.smoothing import smooth as smooth_path
from host.arm.planning.space import Space, polyline_length

PLANNERS: dict[str, Callable] = {
    "rrt": rrt,
    "rrt-connect": rrt_connect,
    "rrt-star": rrt_star,
    "prm": prm,
    "astar": astar,
}
STEP_FRACTION = 0.04
DEFAULT_TIME_BUDGET_S = 5.0
DEFAULT_MAX_NODES = 20000
DEFAULT_MAX_ITERATIONS = 200000


def planner_parameters(planner: str) -> dict[str, object]:
    """The tunable parameters of `planner` and their defaults (inspect.Parameter.empty for
    step, whose default depends on the space)."""
    fn = _planner(planner)
    sig = inspect.signature(fn)
    return {n: p.default for n, p in sig.parameters.items() if p.kind == p.KEYWORD_ONLY}


def _planner(name: str) -> Callable:
    if name not in PLANNERS:
        raise PlanningInputError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
    return PLANNERS[name]


def _check_params(planner: str, space: Space, params: dict) -> dict:
    accepted = planner_parameters(planner)
    unknown = set(params) - set(accepted)
    if unknown:
        raise PlanningInputError(f"{planner} takes no parameter {', '.join(sorted(unknown))}; "
                                 f"its parameters: {', '.join(accepted) or 'none'}")
    out = dict(params)
    if "step" in accepted and out.get("step") is None:
        out["step"] = STEP_FRACTION * float(np.linalg.norm(space.upper - space.lower))
    for name in ("step", "samples", "k", "iterations", "cell_size"):
        value = out.get(name)
        if value is not None and not (isinstance(value, (int, float)) and not
                                      isinstance(value, bool) and math.isfinite(value)
                                      and value > 0):
            raise PlanningInputError(f"{planner}: {name} must be a positive number, not {value!r}")
    bias = out.get("goal_bias")
    if bias is not None and not (isinstance(bias, (int, float)) and 0.0 <= bias <= 1.0):
        raise PlanningInputError(f"{planner}: goal_bias must be in [0, 1], not {bias!r}")
    return out


def plan(space: Space, start, goal, planner: str = "rrt-connect", *, seed: int | None = 0,
         smooth: bool = True, time_budget_s: float = DEFAULT_TIME_BUDGET_S,
         max_nodes: int = DEFAULT_MAX_NODES, max_iterations: int = DEFAULT_MAX_ITERATIONS,
         clock: Callable[[], float] = time.perf_counter, **params) -> PlanResult:
    """A path from start to goal (one point (d,), or several (G, d): the path ends at one of
    them) in `space`. Raises InvalidEndpoint (an end outside or in collision), BudgetExhausted
    (which budget), NoPath (A* proved there is none) or PlanningInputError (a bad parameter)."""
    fn = _planner(planner)
    params = _check_params(planner, space, params)
    start_p = space.endpoint("start", start)
    try:
        goal_arr = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        goal_arr = np.zeros((0,))
    if goal_arr.ndim not in (1, 2) or goal_arr.size == 0:
        raise PlanningInputError(f"plan: give a goal of {space.dim} numbers, or several goals "
                                 f"({space.dim} numbers each)")
    goals = np.array([space.endpoint("goal", g) for g in np.atleast_2d(goal_arr)])
    budget = Budget(planner, time_s=time_budget_s, nodes=max_nodes, iterations=max_iterations,
                    clock=clock)
    rng = np.random.default_rng(seed)
    t0 = clock()
    found = fn(space, start_p, goals, budget, rng, **params)
    t_search = clock() - t0
    path = smooth_path(space, found.path) if smooth else found.path
    t_all = clock() - t0
    return PlanResult(planner, path, polyline_length(path), t_all, found.nodes, found.path,
                      polyline_length(found.path), t_search, found.iterations, seed, params,
                      found.edges)
