"""Objective functions the optimisers of host.studies minimise, by name (`hilbridge study bees
--function NAME`): each a Problem, its box and its known minimum.

    problem = get_problem("rastrigin", dim=3)
    problem.fn(np.zeros(3))       # 0.0: the global minimum
    problem.lower, problem.upper  # the search box

Standard test functions of the optimisation literature, among those Pham & Castellani benchmark
the Bees Algorithm on (Proc. IMechE C 223 (2009) 2919-2938): sphere, Rosenbrock
(scipy.optimize.rosen) and Rastrigin, on their usual boxes. Seed 001's problem, objective(k, b, i)
of eq. 20 over the 12-point path for each trajectory function (eq. 16-18), is a Problem too
(host.studies.seed001): its fn, like these, a module-level function or a functools.partial of one,
which the batch runner sends to worker processes by pickle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import rosen

from host.errors import UsageError


@dataclass(frozen=True)
class Problem:
    """Minimise fn(x) over the box lower <= x <= upper; f_min at x_min when known."""

    name: str
    fn: Callable[[np.ndarray], float]
    lower: np.ndarray
    upper: np.ndarray
    f_min: float | None = None
    x_min: np.ndarray | None = None
    variables: tuple[str, ...] = ()  # their names (default x1..xn)

    @property
    def names(self) -> tuple[str, ...]:
        return self.variables or tuple(f"x{j + 1}" for j in range(self.dim))

    @property
    def dim(self) -> int:
        return int(self.lower.size)


def sphere(x: np.ndarray) -> float:
    """f(x) = sum x_i^2; minimum 0 at x = 0."""
    return float(np.dot(x, x))


def rastrigin(x: np.ndarray) -> float:
    """f(x) = 10 n + sum (x_i^2 - 10 cos(2 pi x_i)); minimum 0 at x = 0, a local minimum near
    every integer point."""
    x = np.asarray(x, dtype=float)
    return float(10.0 * x.size + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x)))


def rosenbrock(x: np.ndarray) -> float:
    """f(x) = sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2 (scipy.optimize.rosen); minimum 0 at
    x = 1, at the end of a long curved valley."""
    return float(rosen(x))


def _box(name, fn, half_width: float, dim: int, x_min: float, centre: float = 0.0) -> Problem:
    return Problem(name, fn, np.full(dim, centre - half_width), np.full(dim, centre + half_width),
                   0.0, np.full(dim, x_min))


# name -> factory(dim) -> Problem; the boxes are the ones these functions are usually run on
PROBLEMS: dict[str, Callable[[int], Problem]] = {
    "sphere": lambda dim: _box("sphere", sphere, 5.12, dim, 0.0),
    "rosenbrock": lambda dim: _box("rosenbrock", rosenbrock, 2.048, dim, 1.0),
    "rastrigin": lambda dim: _box("rastrigin", rastrigin, 5.12, dim, 0.0),
}


def get_problem(name: str, dim: int = 2) -> Problem:
    """The problem of that name in `dim` variables; UsageError naming the known ones."""
    if name not in PROBLEMS:
        raise UsageError(f"unknown function {name!r}; functions are {', '.join(PROBLEMS)}")
    if dim < 1:
        raise UsageError(f"the dimension must be >= 1, got {dim}")
    return PROBLEMS[name](dim)
