"""The batch runner (host.studies.batch): cases in order on every executor, failures kept with
their error, a dead worker's cases reported, Ctrl-C stopping cleanly and saying how far it got,
executor specs refused by name. The 2-worker LocalCluster runs in tests/test_bees.py (one
cluster start for the suite)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from host.errors import UsageError
from host.studies import batch

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Point:
    x: float


def square_or_refuse(case: Point) -> float:
    if case.x < 0:
        raise ValueError(f"negative x {case.x}")
    return case.x * case.x


def die_at_three(case: Point) -> float:
    if case.x == 3:
        os._exit(7)  # the worker process dies, as on a segfault in a C extension
    return case.x


def _points(seed: int, n: int) -> list[Point]:
    # the randomness is drawn when the cases are built, never inside them
    return [Point(float(x)) for x in np.random.default_rng(seed).uniform(-1, 4, n)]


def test_results_come_back_in_case_order_alike_serially_and_on_the_pool():
    cases = _points(3, 40)
    serial = batch.run_batch(square_or_refuse, cases, "serial")
    pooled = batch.run_batch(square_or_refuse, cases, "local:2", chunk_size=3)
    assert [r.index for r in pooled.results] == list(range(40))
    assert [(r.value, r.error) for r in pooled.results] == [(r.value, r.error)
                                                          for r in serial.results]
    assert pooled.executor == "local (2 processes)" and not pooled.interrupted


def test_a_case_that_raises_is_reported_and_the_others_complete():
    cases = [Point(1.0), Point(-2.0), Point(3.0)]
    out = batch.run_batch(square_or_refuse, cases, "local:2")
    assert out.values == [1.0, 9.0]
    (bad,) = out.failed
    assert bad.index == 1 and bad.case == Point(-2.0)
    assert bad.error == "ValueError: negative x -2.0"
    assert "test_batch.py" in bad.where and "square_or_refuse" in bad.where
    assert out.summary().startswith("3 cases, 1 failed, in ")


def test_a_dead_worker_fails_its_cases_with_the_reason_and_none_is_lost():
    out = batch.run_batch(die_at_three, [Point(float(i)) for i in range(6)], "local:2")
    assert len(out.results) == 6 and out.not_run == 0
    assert out.results[3].error.startswith("worker failed: BrokenProcessPool")
    assert all(r.ok or r.error.startswith("worker failed") for r in out.results)


def test_a_study_is_cases_and_a_reducer():
    study = batch.Study(run_case=square_or_refuse, cases=_points(5, 12),
                        reduce=lambda b: (sum(b.values), len(b.failed)), chunk_size=4)
    total, failed = batch.run_study(study, "serial")
    assert failed == sum(c.x < 0 for c in study.cases)
    assert total == pytest.approx(sum(c.x * c.x for c in study.cases if c.x >= 0))


@pytest.mark.parametrize(("spec", "words"), [
    ("threads", "unknown executor 'threads'"),
    ("local:0", "worker count must be an integer >= 1"),
    ("dask-local:two", "worker count must be an integer >= 1"),
    ("dask://", "dask://HOST:PORT"),
])
def test_executor_specs_are_refused_by_name(spec, words):
    with pytest.raises(UsageError, match=words), batch.open_pool(spec):
        pass


_INTERRUPTED = """
import sys, time
from host.studies.batch import run_batch
print("started", flush=True)
out = run_batch(time.sleep, [0.5] * 40, "local:2")
print(out.interrupted, len(out.results), out.not_run, flush=True)
print(out.summary(), flush=True)
"""


def test_sigint_stops_the_batch_cleanly_and_says_how_far_it_got():
    proc = subprocess.Popen([sys.executable, "-c", _INTERRUPTED], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().strip() == "started"
    time.sleep(1.5)  # the pool has started and run a few cases (40 x 0.5 s need 10 s: a
    # loaded machine that delays this process by seconds still signals mid-batch)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    flag, ran, not_run, summary = out.split(None, 3)
    assert flag == "True" and int(ran) + int(not_run) == 40 and int(not_run) > 0
    assert f"; interrupted: {not_run} not run" in summary
    assert "Traceback" not in err
