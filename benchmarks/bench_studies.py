"""host.studies figures: cases per second of the batch runner on each executor, beside the plain
serial loop measured in the same run, for a lockstep case and for a cheap model case.

    studies_mc_cases_s_<executor>      Monte Carlo samples per second (a case = one lockstep run
                                       of the firmware's position step on a perturbed seed004
                                       drive, host.studies.montecarlo.run_sample), on a pool
                                       already open; serial_loop is `for c in cases: f(c)`
    studies_mc_speedup_<executor>      the same, over the serial loop's (median of RUNS)
    studies_pool_start_<executor>      opening the pool (processes started, cluster up)
    studies_model_evals_s_<how>        Rastrigin evaluations per second: the serial loop, one
                                       batch in even chunks on local:2, and the Bees Algorithm's
                                       40-point cycles on local:2 (a round trip per cycle)
    studies_seed001_eval_s_<how>       one evaluation of seed 001's problem (eq. 20 over the
                                       12-point path, the model alone: 24000 controller periods),
                                       the serial loop and per evaluation in Bees cycles on local:2
    studies_seed001_bees_cycle_s       wall time of one Bees cycle on seed 001's problem (40
                                       evaluations) on local:2, the mean over SEED_CYCLES cycles
    studies_seed001_bees_1000_s        1000 such cycles (seed 001's Table 4 run; the goal: <= 60 s
                                       on this machine class), from the cycles measured; with
                                       BENCH_SEED001_FULL=1 the whole 1000-cycle run is timed

On this 2-core machine shared with other jobs the ratios are the figures to read: the
absolute rates move with the load.
"""

from __future__ import annotations

import functools
import os
import statistics
import time

import numpy as np

RUNS = 3
MC_CASES = 16
MODEL_POINTS = 40_000
EXECUTORS = ("serial", "local:1", "local:2", "dask-local:2")
SEED_CYCLES = 3
SEED_SERIAL_EVALS = 5


def _mc_cases():
    from host.studies import montecarlo as mc
    from host.tuning import methods, session

    src = session.plant_source(motor="seed004")
    (design,) = methods.run(src.g, ["margin"])
    factors = mc.draw_factors(mc.DEFAULT_TOLERANCE, MC_CASES, np.random.default_rng(0))
    t_end = float(design.response.t[-1])
    return [mc.Sample(i, f, mc.perturbed(src.drive, f), design.pid, 200.0, t_end)
            for i, f in enumerate(factors)]


def _rate(fn, cases, pool, chunk_size: int = 1) -> float:
    from host.studies import batch

    t = time.perf_counter()
    out = batch.run_batch(fn, cases, pool, chunk_size, progress=False)
    wall = time.perf_counter() - t
    if out.failed:
        raise RuntimeError(f"{len(out.failed)} cases failed: {out.failed[0].error}")
    return len(cases) / wall


def _serial_loop(fn, cases) -> float:
    t = time.perf_counter()
    for c in cases:
        fn(c)
    return len(cases) / (time.perf_counter() - t)


def _available(spec: str) -> bool:
    if not spec.startswith("dask"):
        return True
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def run() -> list[tuple[str, float, str]]:
    from host.cli.emulators import lockstep_emulator
    from host.studies import batch, bees, problems
    from host.studies import montecarlo as mc

    figures = []
    cases = _mc_cases()
    fn = functools.partial(mc.run_sample, lockstep_emulator)
    fn(cases[0])  # imports and first-call costs out of the timings
    loop = statistics.median(_serial_loop(fn, cases) for _ in range(RUNS))
    figures.append(("studies_mc_cases_s_serial_loop", loop, f"cases/s (median of {RUNS})"))
    for spec in EXECUTORS:
        if not _available(spec):
            continue
        t = time.perf_counter()
        with batch.open_pool(spec) as pool:
            start = time.perf_counter() - t
            _rate(fn, cases[:pool.workers], pool)  # each worker imports and warms up
            rate = statistics.median(_rate(fn, cases, pool) for _ in range(RUNS))
        name = spec.replace(":", "")
        figures += [(f"studies_pool_start_{name}", start, "s"),
                    (f"studies_mc_cases_s_{name}", rate, f"cases/s (median of {RUNS})"),
                    (f"studies_mc_speedup_{name}", rate / loop, "x serial loop")]

    problem = problems.get_problem("rastrigin", 3)
    points = [bees.Candidate(x) for x in np.random.default_rng(1).uniform(
        problem.lower, problem.upper, size=(MODEL_POINTS, problem.dim))]
    evaluate = functools.partial(bees.evaluate, problem.fn)
    figures.append(("studies_model_evals_s_serial_loop", _serial_loop(evaluate, points),
                    "evals/s"))
    with batch.open_pool("local:2") as pool:
        _rate(evaluate, points[:2], pool)
        one = _rate(evaluate, points, pool, batch.even_chunks(len(points), pool.workers))
        t = time.perf_counter()
        r = bees.minimise(problem, 4000, executor=pool)
        cycles = r.evaluations / (time.perf_counter() - t)
    figures += [("studies_model_evals_s_local2_one_batch", one, "evals/s (even chunks)"),
                ("studies_model_evals_s_local2_bees_cycles", cycles,
                 f"evals/s ({bees.BeesParameters().evaluations_per_cycle} a batch)")]
    return figures + _seed001()


def _seed001() -> list[tuple[str, float, str]]:
    """The Bees Algorithm on seed 001's problem (the sinusoidal function): a cycle's wall time."""
    from host.studies import batch, bees, seed001

    problem = seed001.seed001_problem("sinusoidal")
    x = np.array(seed001.start_gains())
    problem.fn(x)  # the plant, the path's samples and the controller made out of the timing
    t = time.perf_counter()
    for _ in range(SEED_SERIAL_EVALS):
        problem.fn(x)
    serial = (time.perf_counter() - t) / SEED_SERIAL_EVALS
    params = bees.BeesParameters()
    full = os.environ.get("BENCH_SEED001_FULL") == "1"
    cycles = seed001.ITERATIONS if full else SEED_CYCLES
    with batch.open_pool("local:2") as pool:
        batch.run_batch(problem.fn, [x, x], pool)  # each worker makes its plant first
        r = bees.minimise(problem, params.ns + cycles * params.evaluations_per_cycle,
                          params, seed=0, executor=pool)
    n, _ = np.array(r.history).T
    # history: after the scouts, then after each cycle; a cycle's time from the total
    cycle_s = r.wall_s / (len(n) - 1 + params.ns / params.evaluations_per_cycle)
    per_eval = r.wall_s / r.evaluations
    return [
        ("studies_seed001_eval_s_serial_loop", serial, f"s (mean of {SEED_SERIAL_EVALS})"),
        ("studies_seed001_eval_s_local2_bees_cycles", per_eval, "s per evaluation"),
        ("studies_seed001_bees_cycle_s", cycle_s,
         f"s ({params.evaluations_per_cycle} evaluations, local:2, {cycles} cycles)"),
        ("studies_seed001_bees_1000_s", r.wall_s if full else cycle_s * seed001.ITERATIONS,
         "s (timed)" if full else f"s (extrapolated from {cycles} cycles; goal <= 60)"),
    ]


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value:.4g} {unit}")
