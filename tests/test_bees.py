"""The Bees Algorithm (host.studies.bees) and the Bees study (host.studies.optimisers): the known
minima of the standard test functions within a budget, the budget kept, failed evaluations
counted and survived, the same seed giving the same search serially, on the process pool and on
a 2-worker Dask LocalCluster (the suite's one cluster), where a case that raises is reported
too."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from host.studies import batch, bees, optimisers, problems


def _found(result, problem, f_tol, x_tol) -> bool:
    return (result.f_best - problem.f_min < f_tol
            and float(np.max(np.abs(result.x_best - problem.x_min))) < x_tol)


def test_sphere_minimum_within_4000_evaluations():
    p = problems.get_problem("sphere", 3)
    for seed in range(3):
        assert _found(bees.minimise(p, 4000, seed=seed), p, 1e-9, 1e-4)


def test_rosenbrock_valley_followed_to_its_minimum_within_10000_evaluations():
    p = problems.get_problem("rosenbrock", 2)
    for seed in range(2):
        assert _found(bees.minimise(p, 10_000, seed=seed), p, 5e-3, 0.1)


def test_rastrigin_global_minimum_among_its_local_ones_in_most_runs():
    # 120 local minima in the box: a run may end in one beside the global (f ~ 1), most do not
    p = problems.get_problem("rastrigin", 2)
    runs = [bees.minimise(p, 8000, seed=seed) for seed in range(4)]
    assert sum(_found(r, p, 1e-6, 1e-4) for r in runs) >= 3
    assert all(r.f_best < 1.0 + 1e-3 for r in runs)  # else in the nearest local minimum


def test_the_budget_is_kept_and_the_history_only_improves():
    params = bees.BeesParameters()
    r = bees.minimise(problems.get_problem("rastrigin", 3), 1000, params, seed=2)
    assert params.evaluations_per_cycle == 40
    assert 1000 - params.evaluations_per_cycle < r.evaluations <= 1000
    n, f = np.array(r.history).T
    assert n[0] == params.ns and n[-1] == r.evaluations
    assert np.all(np.diff(f) <= 0) and f[-1] == r.f_best


def _nan_left_of_zero(x):
    return math.nan if x[0] < 0 else float(np.sum((x - 0.5) ** 2))


def test_a_failing_evaluation_counts_as_worst_and_the_search_goes_on():
    p = problems.Problem("half", _nan_left_of_zero, np.full(2, -2.0), np.full(2, 2.0))
    r = bees.minimise(p, 4000, seed=1)
    assert r.failed > 0 and r.first_error.startswith("ValueError: the objective returned nan")
    assert r.f_best < 1e-8 and np.allclose(r.x_best, 0.5, atol=1e-4)


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"ne": 6}, "ne <= nb"), ({"nrb": 12}, "nrb <= nre"), ({"shrink": 1.0}, "shrink"),
    ({"stlim": 0}, "stlim"), ({"ngh": 0.0}, "ngh"),
])
def test_parameters_that_make_no_algorithm_are_refused(kwargs, words):
    with pytest.raises(ValueError, match=words):
        bees.BeesParameters(**kwargs)


def test_the_three_optimisers_meet_the_same_budget_and_the_figure_is_drawn(tmp_path):
    p = problems.get_problem("sphere", 2)
    runs = optimisers.compare(p, 1500, seed=4, executor="serial")
    assert [r.name for r in runs] == list(optimisers.OPTIMISERS)
    for r in runs:
        if r.name == "bees_algorithm" and r.error:
            pytest.skip(f"the reference implementation is {r.error}")
        assert 0 < r.evaluations <= 1500 and r.f_best < 1e-4, r.name
    path = optimisers.convergence_figure([(p, runs)], tmp_path / "convergence.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def local_cluster():
    pytest.importorskip("distributed")
    with batch.open_pool("dask-local:2") as pool:
        yield pool


def test_the_same_seed_gives_the_same_search_serially_on_the_pool_and_on_dask(local_cluster):
    p = problems.get_problem("rastrigin", 3)
    runs = [bees.minimise(p, 400, seed=7, executor=ex)
            for ex in ("serial", "local:2", local_cluster)]
    assert local_cluster.label == "dask-local (2 workers)" and local_cluster.workers == 2
    for r in runs[1:]:
        assert r.history == runs[0].history
        assert np.array_equal(r.x_best, runs[0].x_best) and r.f_best == runs[0].f_best


def test_a_case_that_raises_on_dask_is_reported_and_the_others_complete(local_cluster):
    cases = [bees.Candidate(np.array(x)) for x in ([1.0, 2.0], [math.nan, 0.0], [3.0, 0.0])]
    out = batch.run_batch(functools.partial(bees.evaluate, problems.sphere), cases,
                          local_cluster)
    assert out.values == [5.0, 9.0]
    (bad,) = out.failed
    assert bad.index == 1 and bad.error.startswith("ValueError: the objective returned nan")
