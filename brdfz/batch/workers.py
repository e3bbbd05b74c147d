"""Run one function over many inputs in worker processes; a failing input fails alone.

Workers are started with ``spawn``: ONNX Runtime sessions (and OpenMP thread pools) are not
fork-safe. Each worker's thread pools are capped at ``cores // jobs`` threads through the
environment it starts with (read by ONNX Runtime sessions through ``BRDFZ_THREADS``, by OpenMP,
MKL and OpenBLAS when they load, and by Dr.Jit's pool through :func:`cap_drjit_threads`), so
``-j N`` never runs more busy threads than cores. With one job, tasks run in this process, one
after the other, with all cores available to each.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from ..runtime.session import default_threads

THREAD_VARIABLES = ("BRDFZ_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@dataclass
class Outcome:
    """What one task gave: ``value`` when it worked, else ``error`` (one line; tasks raise errors
    that name their input)."""

    index: int
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def resolve_jobs(jobs: int | None, tasks: int) -> int:
    """Worker count for ``-j``: 0 = one per core; never more workers than tasks."""
    cores = default_threads()
    n = cores if not jobs else jobs
    return max(1, min(n, tasks))


def threads_per_worker(jobs: int) -> int:
    return max(1, default_threads() // max(1, jobs))


@contextmanager
def _worker_environment(threads: int) -> Iterator[None]:
    # Spawned workers copy the environment when they start: set it around the pool's start only.
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: str(threads) for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def describe_failure(exc: BaseException) -> str:
    """One line for a failed input: the library's own message (with the file it names), or the
    exception's type and text."""
    from ..errors import BrdfzError

    if isinstance(exc, BrdfzError):
        return " ".join(str(exc).split())
    if isinstance(exc, MemoryError):
        return "out of memory"
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _run_one(func: Callable, index: int, task) -> Outcome:
    try:
        return Outcome(index, value=func(task))
    except Exception as e:  # noqa: BLE001 - one input's failure is reported, the batch goes on
        return Outcome(index, error=describe_failure(e))


def cap_drjit_threads() -> None:
    """Size Dr.Jit's thread pool (Mitsuba's LLVM and scalar renders, Embree) to ``BRDFZ_THREADS``.

    Dr.Jit reads no environment variable for it, so workers that render call this after importing
    Mitsuba and before their first scene; without ``BRDFZ_THREADS`` the pool keeps one thread per core.
    """
    n = os.environ.get("BRDFZ_THREADS")
    if n:
        import drjit

        if drjit.thread_count() != int(n):
            drjit.set_thread_count(max(1, int(n)))


def run_tasks(func: Callable, tasks: Sequence, jobs: int = 1, init: Callable | None = None,
              init_args: tuple = ()) -> Iterator[Outcome]:
    """Yield an :class:`Outcome` per task as each finishes (in any order; ``index`` says which).

    ``func`` must be a module-level function (it is pickled to the workers by name). ``init``, a
    module-level function too, runs once in each worker before its first task with ``init_args``
    (sent once per worker, not per task: the place for state every task shares). With one job,
    tasks run in this process and ``init`` is not called: the caller's own state serves them. A
    worker that dies (killed, out of memory) breaks the pool: the tasks unfinished then are reported
    as failed, and the finished ones are kept.
    """
    if not tasks:
        return
    if jobs <= 1:
        for i, t in enumerate(tasks):
            yield _run_one(func, i, t)
        return
    ctx = multiprocessing.get_context("spawn")
    with _worker_environment(threads_per_worker(jobs)):
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init, initargs=init_args)
        # Start every worker now, while the capped environment is in place.
        pending = {pool.submit(_run_one, func, i, t): i for i, t in enumerate(tasks)}
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                try:
                    yield fut.result()
                except Exception as e:  # noqa: BLE001 - the worker process itself died
                    yield Outcome(i, error=f"worker process failed: {describe_failure(e)}")
    finally:
        for fut in pending:
            fut.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
