"""The impedance controller against the model alone (host/studies/impedance_model.py): the 12-point
path's objectives (seed 001 eq. 20) with the seed's starting gains against Table 4, the same C
step called from Python, unstable gains reported, paths refused before they run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.arm.ik import Unreachable
from host.arm.impedance import Diverged, Gains
from host.studies.impedance_model import ModelLoop, check_run, objective, path_samples
from host.studies.paths import SEED001_I, SEED001_PATH, PathError, TimedPath

SEED_TABLE4 = {"step": 911.48, "sinusoidal": 351.34, "sigmoid": 532.45}


@pytest.fixture(scope="module")
def initial():
    return {f: objective(25.0, 3.0, SEED001_I, f) for f in SEED_TABLE4}


def test_initial_objectives_keep_the_seeds_order_and_ratios(initial):
    """Seed 001 Table 4 with k = 25, b = 3: step 911.48 > sigmoid 532.45 > sinusoidal 351.34,
    i.e. 2.59 : 1.52 : 1. Here the same order, and the ratios within 25 % of the seed's
    (measured 2.65 and 1.42); the magnitudes are the arm's (docs/impedance.md)."""
    print({f: round(v, 3) for f, v in initial.items()})
    assert initial["step"] > initial["sigmoid"] > initial["sinusoidal"] > 0
    for f in ("step", "sigmoid"):
        ratio, seed = initial[f] / initial["sinusoidal"], SEED_TABLE4[f] / SEED_TABLE4["sinusoidal"]
        assert abs(math.log(ratio / seed)) < math.log(1.25), (f, ratio, seed)


def test_the_seeds_optimised_gains_track_the_path_better(initial):
    """Table 4's Bees result for the sinusoidal function (k 245.37, b 44.91, i 19.44) is far
    below the starting gains' objective on this arm too (the seed: 351.34 -> 1.15)."""
    tuned = objective(245.37, 44.91, 19.44, "sinusoidal")
    print(f"sinusoidal: {initial['sinusoidal']:.3f} -> {tuned:.4f} m^2 s")
    assert tuned < initial["sinusoidal"] / 20


def test_the_loop_in_python_computes_the_same_run():
    """The plant's loop calling back into Python for each period (controller.step and the
    guards) gives the run the C step gives: one controller, both loops. Two segments."""
    path = TimedPath("two", SEED001_PATH.times[:3], SEED001_PATH.points[:3])
    loop = ModelLoop()
    desired = path_samples("sigmoid", path)
    runs = [loop.run(loop.controller(Gains(25.0, 3.0, SEED001_I)), desired, python_step=p)
            for p in (False, True)]
    assert runs[0].objective_m2_s > 0.1
    assert runs[1].objective_m2_s == pytest.approx(runs[0].objective_m2_s, rel=1e-12)
    np.testing.assert_allclose(runs[1].q, runs[0].q, atol=1e-12)
    # the drives did work: each motor's electrical energy over the 8 s
    assert np.all(runs[0].energy_j > 0)


@pytest.mark.parametrize("gains, reason", [
    ((25.0, 0.0, 300.0), "a joint left its range"),          # the integral: a growing swing
    ((25.0, 20000.0, 0.0), "a current chattered between its limits"),  # b T / m > 2
])
def test_destabilising_gains_are_reported_not_run_on(gains, reason):
    loop = ModelLoop()
    run = loop.run(loop.controller(Gains(*gains)), path_samples("sinusoidal"))
    assert run.diverged is not None and reason in run.diverged
    assert run.diverged_at_s < 5.0 and len(run.t_s) < len(path_samples("sinusoidal").t_s)
    with pytest.raises(Diverged, match=r"unstable at t = .* with k = 25, b = .*: joint \d"):
        check_run(run, Gains(*gains))
    assert objective(*gains, "sinusoidal") == math.inf


def test_an_unreachable_point_is_refused_with_its_distance():
    far = TimedPath("far", (0.0, 4.0), ((1.2, 0.0, 1.2), (2.5, 0.0, 0.2625)))
    with pytest.raises(Unreachable, match=r"0.5 m outside the workspace"):
        objective(25.0, 3.0, 1.0, "sinusoidal", far)


def test_paths_without_length_or_time_are_refused():
    with pytest.raises(PathError, match="no length"):
        TimedPath("still", (0.0, 4.0), ((1.2, 0.0, 1.2), (1.2, 0.0, 1.2)))
    with pytest.raises(PathError, match="times must increase"):
        TimedPath("instant", (0.0, 0.0), ((1.2, 0.0, 1.2), (1.0, 0.0, 1.2)))
    with pytest.raises(PathError, match="at least two points"):
        TimedPath("one", (0.0,), ((1.2, 0.0, 1.2),))
