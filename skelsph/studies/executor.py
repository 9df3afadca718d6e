"""The one executor of the suite's studies: validate, report, converge and sweep all run their cases here.

``local`` (the default) is a process pool on this machine, one process per core unless ``jobs`` says
otherwise; ``dask://HOST:PORT`` hands the same calls to a dask.distributed cluster through
``Client.get_executor()`` (``pip install 'skelsph[dask]'``). Calls are submitted in the order given
(put the longest first, so the pool finishes together) and their results come back in that order.
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any, Callable

from skelsph.schema import CaseError


@contextmanager
def executor(spec: str = "local", jobs: int | None = None, fresh_workers: bool = False):
    """An Executor for ``spec``; ``fresh_workers``: a new process per call (each sets its own threads)."""
    if spec.startswith("dask://"):
        try:
            from distributed import Client
        except ImportError:
            raise CaseError("--executor", "executor", spec, "needs dask.distributed (pip install 'skelsph[dask]')") from None
        client = Client(spec[len("dask://"):])
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    if spec != "local":
        raise CaseError("--executor", "executor", spec, "expected 'local' or 'dask://HOST:PORT'")
    kwargs = {"max_tasks_per_child": 1} if fresh_workers else {}
    workers = max(1, jobs or os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers, initializer=share_the_cores,
                             initargs=(max(1, (os.cpu_count() or 1) // workers),), **kwargs) as pool:
        yield pool


def share_the_cores(threads: int) -> None:
    """Limit this process's BLAS and OpenMP threads to ``threads`` (a pool process: the cores over the
    processes). OpenBLAS's threads spin while they wait for work, so processes that together run more
    of them than there are cores slow each other many times over."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=threads)


def worker_count(jobs: int | None, n_calls: int) -> int:
    """Processes worth starting for ``n_calls`` calls: ``jobs`` (default one per core), at most one per call."""
    return max(1, min(jobs or os.cpu_count() or 1, n_calls))


def run_calls(fn: Callable, calls: list[tuple], spec: str = "local", jobs: int | None = None,
              on_done: Callable[[int, Any], None] | None = None, on_wait: Callable[[list[int]], None] | None = None,
              catch: bool = False, fresh_workers: bool = False, pool: Executor | None = None) -> list:
    """``[fn(*args) for args in calls]`` on the executor; ``on_done(index, result)`` as each finishes,
    ``on_wait(running indices)`` every few seconds; ``catch``: a call that raises gives its exception
    as its result instead of stopping the study."""
    if not calls:
        return []
    results: list[Any] = [None] * len(calls)

    def collect(ex):
        pending = {ex.submit(fn, *args): k for k, args in enumerate(calls)}
        while pending:
            if on_wait is not None:
                on_wait([pending[f] for f in pending if f.running()])
            done, _ = wait(pending, timeout=5.0, return_when=FIRST_COMPLETED)
            for f in done:
                k = pending.pop(f)
                try:
                    results[k] = f.result()
                except BaseException as exc:  # noqa: BLE001 - the worker itself may have died
                    if not catch:
                        raise
                    results[k] = exc
                if on_done is not None:
                    on_done(k, results[k])

    if pool is not None:
        collect(pool)
    else:
        with executor(spec, worker_count(jobs, len(calls)), fresh_workers) as ex:
            collect(ex)
    return results
