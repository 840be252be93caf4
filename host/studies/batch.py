"""The batch runner: a study is a list of independent cases and a reducer; the cases run through a
concurrent.futures.Executor and come back in case order, each with its value or its error.

    from host.studies.batch import Study, run_study, open_pool, run_batch
    study = Study(run_case=sample, cases=[Case(i, x) for i, x in enumerate(xs)], reduce=summary)
    out = run_study(study, "local")              # a process pool sized to the usable cores
    out = run_study(study, "dask-local:2")       # a 2-worker Dask LocalCluster (the dask extra)
    with open_pool("dask://10.0.0.5:8786") as pool:   # a running Dask scheduler
        for batch in batches:                    # many batches on one pool (the Bees' cycles)
            result = run_batch(sample, batch, pool)

Executors (the CLI's --executor): `local` (default: a ProcessPoolExecutor with one process per
usable core), `local:N`, `serial` (in the calling thread: the reference the others are compared
with), `dask://HOST:PORT` (distributed.Client's concurrent.futures executor on that scheduler),
`dask-local:N` (a LocalCluster of N single-threaded worker processes, started and stopped here).
Or any concurrent.futures.Executor object, used as given and left open. There is no scheduler
of our own: the executor decides where a case runs.

What a user relies on:
- Determinism: whatever is random is drawn when the cases are built (in the calling process),
  never inside a case, so a seeded study gives the same values on every executor and with any
  chunking; results are returned sorted by case index.
- Nothing is lost: a case that raises is reported (CaseResult.error, .where) and the others
  complete; a worker that dies fails the cases it held, with the reason.
- SIGINT (Ctrl-C) stops the batch cleanly: the cases not started are cancelled, the ones running
  finish and are kept (pool workers ignore SIGINT, so only the caller sees it), and the result
  says how far it got (BatchResult.interrupted, .not_run, summary()).
- A progress bar on stderr (tqdm, the studies extra; none without it) once a batch has run for
  PROGRESS_DELAY_S, when stderr is a terminal.

Cases and the case function travel to the workers by pickle (the process pool) or cloudpickle
(Dask): a module-level function or a functools.partial of one, and dataclass cases. A cheap case
(a model evaluation) costs less than its trip to a worker; chunk_size groups cases into one task.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from host.errors import HilbridgeError, UsageError

PROGRESS_DELAY_S = 1.0  # shorter batches show no bar
DASK_CONNECT_TIMEOUT_S = 10.0
EXECUTORS = "local, local:N, serial, dask://HOST:PORT, dask-local:N"


class ExecutorUnavailable(HilbridgeError):
    """The executor asked for cannot be had here (Dask not installed, scheduler unreachable)."""


# -- results -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CaseResult:
    """One case's outcome: its value, or the error it raised (`Type: message`) and where."""

    index: int
    case: Any
    value: Any = None
    error: str = ""
    where: str = ""  # file:line in function of the innermost frame that raised
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.error


@dataclass
class BatchResult:
    """The cases that ran, in case order; how many did not (interrupted), and on what."""

    results: list[CaseResult]
    total: int
    executor: str
    wall_s: float
    interrupted: bool = False

    @property
    def failed(self) -> list[CaseResult]:
        return [r for r in self.results if not r.ok]

    @property
    def values(self) -> list:
        """The values of the cases that succeeded, in case order."""
        return [r.value for r in self.results if r.ok]

    @property
    def not_run(self) -> int:
        return self.total - len(self.results)

    def summary(self) -> str:
        """`100 cases, 2 failed, in 3.1 s on local (2 processes)`, plus how far an interrupted
        batch got."""
        failed = len(self.failed)
        text = (f"{len(self.results)} of {self.total} cases ran" if self.interrupted
                else f"{self.total} cases")
        text += f", {failed} failed" if failed else ""
        text += f", in {self.wall_s:.3g} s on {self.executor}"
        if self.interrupted:
            text += f"; interrupted: {self.not_run} not run"
        return text


@dataclass(frozen=True)
class Study:
    """A study: independent cases (a dataclass each), the function that runs one, and the
    reducer that turns the BatchResult into the study's answer."""

    run_case: Callable[[Any], Any]
    cases: Sequence[Any]
    reduce: Callable[[BatchResult], Any]
    chunk_size: int = 1


# -- executors -----------------------------------------------------------------------------------


class SerialExecutor(cf.Executor):
    """Runs each call at submit, in the calling thread: the serial loop, as an Executor."""

    def submit(self, fn, /, *args, **kwargs):
        future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001  (the future carries it, as a pool's would)
            future.set_exception(exc)
        return future


@dataclass
class Pool:
    """An open executor, what to call it, how many cases it runs at once, and what closes it
    (in order: the executor, then what it runs on)."""

    executor: cf.Executor
    label: str
    workers: int
    close: list = field(default_factory=list, repr=False)


def usable_cores() -> int:
    """The cores this process may run on (its affinity), not the machine's count."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the caller, which cancels what has not started."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _count(text: str, spec: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise UsageError(f"executor {spec!r}: the worker count must be an integer >= 1")
    return n


def _dask():
    try:
        import distributed
    except ImportError:
        raise ExecutorUnavailable(
            "a Dask executor needs the dask extra: pip install 'hilbridge[dask]'"
        ) from None
    return distributed


def _dask_pool(client, label: str, closers: list) -> Pool:
    threads = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
    # pure=False: two equal cases are two tasks (Dask would otherwise run one and share it)
    executor = client.get_executor(pure=False)
    # shutdown(wait=False) cancels what is left (a finished batch has nothing left)
    return Pool(executor, label, max(threads, 1),
                [lambda: executor.shutdown(wait=False), *closers])


@contextlib.contextmanager
def open_pool(spec: str | cf.Executor | Pool | None = None) -> Iterator[Pool]:
    """The executor named by spec (EXECUTORS; None is `local`), open for the block and shut down
    after it; an Executor or Pool given is used as it is and left open. UsageError for a spec
    that names none, ExecutorUnavailable when it cannot be had."""
    if isinstance(spec, Pool):
        yield spec
        return
    if isinstance(spec, cf.Executor):
        yield Pool(spec, type(spec).__name__, usable_cores())
        return
    spec = "local" if spec is None else spec.strip()
    if spec == "serial":
        pool = Pool(SerialExecutor(), "serial", 1)
    elif spec == "local" or spec.startswith("local:"):
        n = usable_cores() if spec == "local" else _count(spec[6:], spec)
        executor = cf.ProcessPoolExecutor(max_workers=n, initializer=_ignore_sigint)
        pool = Pool(executor, f"local ({n} process{'es' if n > 1 else ''})", n,
                    [lambda: executor.shutdown(wait=True, cancel_futures=True)])
    elif spec.startswith("dask-local:"):
        n = _count(spec[11:], spec)
        distributed = _dask()
        # single-threaded worker processes: a case is mostly Python holding the GIL (the wire
        # protocol between the board's C steps, python-control), so threads would take turns
        # silence_logs: the nannies' warnings (a worker slow to stop on a loaded machine) are
        # not the user's business; errors still show
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR)
        client = distributed.Client(cluster)
        pool = _dask_pool(client, f"dask-local ({n} workers)", [client.close, cluster.close])
    elif spec.startswith("dask://"):
        address = spec[7:]
        if not address or ":" not in address:
            raise UsageError(f"executor {spec!r}: give the scheduler as dask://HOST:PORT")
        distributed = _dask()
        try:
            client = distributed.Client(f"tcp://{address}", timeout=DASK_CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise ExecutorUnavailable(
                f"cannot reach the Dask scheduler at {address}: {exc}"
            ) from None
        pool = _dask_pool(client, f"dask {address}", [client.close])
    else:
        raise UsageError(f"unknown executor {spec!r}; executors are {EXECUTORS}")
    try:
        yield pool
    finally:
        for close in pool.close:
            close()


# -- running -------------------------------------------------------------------------------------


def _where(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    f = frames[-1]
    return f"{f.filename}:{f.lineno} in {f.name}"


def _error(exc: BaseException) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_chunk(fn: Callable, chunk: Sequence[tuple[int, Any]]) -> list[tuple]:
    """Run each (index, case) of a chunk on the worker: (value, error, where, wall_s) per case,
    in chunk order (the cases stay with the caller: only the outcomes travel back). A case that
    raises is kept with its error and the chunk goes on."""
    out = []
    for _, case in chunk:
        t0 = time.perf_counter()
        try:
            value = fn(case)
        except Exception as exc:  # noqa: BLE001  (every case error is a result, never lost)
            out.append((None, _error(exc), _where(exc), time.perf_counter() - t0))
            continue
        out.append((value, "", "", time.perf_counter() - t0))
    return out


def even_chunks(n_cases: int, workers: int) -> int:
    """The chunk size that gives each worker one task (cheap cases: the trips cost more)."""
    return max(1, math.ceil(n_cases / max(workers, 1)))


def _progress(total: int, label: str, show: bool | None):
    if show is False or total == 0:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # the studies extra: the batch runs the same without its bar
        return None

    return tqdm(total=total, unit="case", desc=label, file=sys.stderr, leave=False,
                delay=PROGRESS_DELAY_S, disable=None if show is None else False)


def run_batch(
    fn: Callable[[Any], Any],
    cases: Sequence[Any],
    executor: str | cf.Executor | Pool | None = None,
    chunk_size: int = 1,
    progress: bool | None = None,
) -> BatchResult:
    """Run fn(case) for every case on the executor (a spec, an Executor or an open Pool) and
    return their results in case order. progress: None shows the bar on a terminal for batches
    longer than PROGRESS_DELAY_S, True always, False never."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    indexed = list(enumerate(cases))
    chunks = [indexed[i:i + chunk_size] for i in range(0, len(indexed), chunk_size)]
    with open_pool(executor) as pool:
        t0 = time.perf_counter()
        results: list[CaseResult] = []
        bar = _progress(len(indexed), pool.label, progress)
        interrupted = False
        pending: dict[cf.Future, list] = {}
        try:
            for chunk in chunks:  # the serial executor runs each chunk here, at submit
                pending[pool.executor.submit(run_chunk, fn, chunk)] = chunk
                if isinstance(pool.executor, SerialExecutor):
                    _collect(pending, results, bar)
            while pending:
                _collect(pending, results, bar, block=True)
        except KeyboardInterrupt:
            interrupted = True
            _cancel(pending, results, bar)
        finally:
            if bar is not None:
                bar.close()
        results.sort(key=lambda r: r.index)
        return BatchResult(results, len(indexed), pool.label, time.perf_counter() - t0,
                           interrupted)


def _take(future: cf.Future, chunk: list, results: list, bar) -> None:
    exc = future.exception()
    if exc is None:
        done = [CaseResult(i, case, *outcome)
                for (i, case), outcome in zip(chunk, future.result(), strict=True)]
    else:  # the worker itself failed (died, or the case could not be sent): every case of it
        done = [CaseResult(i, case, error=f"worker failed: {_error(exc)}") for i, case in chunk]
    results.extend(done)
    if bar is not None:
        bar.update(len(done))


def _collect(pending: dict, results: list, bar, block: bool = False) -> None:
    if block:
        finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
    else:
        finished = [f for f in pending if f.done()]
    for future in finished:
        _take(future, pending.pop(future), results, bar)


def _cancel(pending: dict, results: list, bar) -> None:
    """After Ctrl-C: cancel what has not started, keep what finishes of what had (a second
    Ctrl-C gives those up too)."""
    running = [f for f in pending if not f.cancel()]
    with contextlib.suppress(KeyboardInterrupt):
        for future in cf.as_completed(running):
            if not future.cancelled():
                _take(future, pending[future], results, bar)
    pending.clear()


def run_study(study: Study, executor: str | cf.Executor | Pool | None = None,
              progress: bool | None = None):
    """study.reduce(run_batch(study.run_case, study.cases, executor))."""
    return study.reduce(run_batch(study.run_case, study.cases, executor, study.chunk_size,
                                  progress))

