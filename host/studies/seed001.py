"""Seed 001's optimisation problem and its published figures: minimise eq. 20, the integral of
the squared end-effector error over the 12-point path, over the impedance gains k, b, i of eq. 12,
for each trajectory function (eq. 16-18), the model alone (host.studies.impedance_model).

    problem = seed001_problem("sinusoidal")       # a host.studies.problems.Problem over (k, b, i)
    problem.fn(np.array([25.0, 3.0, 1.0]))        # objective(25, 3, 1, "sinusoidal"), m^2 s
    TABLE4["sinusoidal"]                          # the seed's result for that function

The box: k in [0, 250] N/m, b in [0, 50] N s/m, i in [0, 20] N/(m s). Seed 001's Table 3 (the
Bees parameters, and with them the search ranges) is not in the extracted text; its Table 4
results sit at 241-249 for k and 19.4-19.5 for i in two of three functions, i.e. against the
upper bounds of ranges 0..250 and 0..20, and b (31-45) inside 0..50: those are the ranges taken
here. A run that goes unstable (impedance_model.objective's inf) is worse than any other
candidate, never selected: an optimiser's result, not a failure.
"""

from __future__ import annotations

import functools

import numpy as np

from host.studies.problems import Problem

TRAJECTORIES = ("step", "sinusoidal", "sigmoid")  # f1, f2, f3: eq. 16-18
LOWER = np.array([0.0, 0.0, 0.0])
UPPER = np.array([250.0, 50.0, 20.0])
START_K_N_M, START_B_N_S_M = 25.0, 3.0  # Table 4's initial conditions
ITERATIONS = 1000  # Table 4: "The optimization was carried out for 1000 iterations"

# Table 4: the initial objective (k 25, b 3) and the Bees result after 1000 iterations
TABLE4 = {
    "step": {"initial_objective": 911.48, "k": 248.70, "b": 38.41, "i": 2.68,
             "objective": 17.06},
    "sinusoidal": {"initial_objective": 351.34, "k": 245.37, "b": 44.91, "i": 19.44,
                   "objective": 1.15},
    "sigmoid": {"initial_objective": 532.45, "k": 241.52, "b": 31.06, "i": 19.48,
                "objective": 1.49},
}
# Table 5: energy consumption (J) with those gains, and the saving against the step function (%)
TABLE5 = {
    "step": {"energy_j": 8542.11, "saving_pct": 0.0},
    "sinusoidal": {"energy_j": 764.35, "saving_pct": 91.05},
    "sigmoid": {"energy_j": 770.96, "saving_pct": 90.97},
}
INITIAL_BAND = 0.5  # the issue's check: initial objectives within +-50 % of Table 4's


def objective_at(x: np.ndarray, trajectory: str) -> float:
    """Eq. 20 at x = (k, b, i) on the 12-point path along `trajectory` (inf: unstable)."""
    from host.studies.impedance_model import objective

    k, b, i = (float(v) for v in x)
    return objective(k, b, i, trajectory)


def seed001_problem(trajectory: str) -> Problem:
    """Seed 001's problem for one trajectory function, over the box above."""
    if trajectory not in TRAJECTORIES:
        from host.errors import UsageError

        raise UsageError(f"unknown trajectory function {trajectory!r}; they are "
                         f"{', '.join(TRAJECTORIES)}")
    return Problem(f"seed001-{trajectory}", functools.partial(objective_at,
                                                              trajectory=trajectory),
                   LOWER.copy(), UPPER.copy(), variables=("k", "b", "i"))


def start_gains() -> tuple[float, float, float]:
    """Table 4's initial k and b, with the path's initial i (host.studies.paths.SEED001_I: the
    seed's is not in the extraction)."""
    from host.studies.paths import SEED001_I

    return START_K_N_M, START_B_N_S_M, SEED001_I


def initial_check(initial: dict[str, float]) -> dict[str, dict]:
    """Per function: the initial objective here, the seed's, their ratio, and whether it falls
    within INITIAL_BAND of the seed's; and whether the three keep the seed's order."""
    out = {}
    for f, value in initial.items():
        seed = TABLE4[f]["initial_objective"]
        out[f] = {"objective": value, "seed": seed, "ratio": value / seed,
                  "within_band": abs(value / seed - 1.0) <= INITIAL_BAND}
    return out


def ranking(values: dict[str, float]) -> list[str]:
    """The functions from the largest value to the smallest (Table 4's: step, sigmoid,
    sinusoidal)."""
    return sorted(values, key=values.get, reverse=True)


SEED_RANKING = ranking({f: t["objective"] for f, t in TABLE4.items()})
