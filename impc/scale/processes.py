"""Shards in worker processes of this machine: the cores a single Python process leaves idle.

A stage's shards are independent (each flight's seed comes from its index, DESIGN §2), and
much of a shard's time is Python driving small array operations (RotorPy's ~100 torch ops
per derivative, the simulator's loop), which one process runs on one core. ``workers``
spawned processes run that many shards at once; results come back in job order, so the
outputs are the same bytes as :class:`~impc.scale.executor.LocalExecutor`'s.

Jobs travel as cloudpickle (as Ray sends them): a shard's controller and estimator
factories are closures, which the standard pickle refuses. Workers are *spawned*, not
forked: torch's and numba's thread pools are not safe to fork once started. A spawned
worker inherits the environment, so the code-path pins (:mod:`impc.runtime`) and numba's
on-disk cache apply to it as to this process. Each worker runs numba's kernels on
the machine's CPUs divided among the workers (at least one thread);
the thread count never moves a byte (each problem has its own scratch on any thread).
torch keeps its pinned intra-op thread count, which its reductions split by.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import pickle
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

import cloudpickle

from impc.errors import ImpcError
from impc.scale.executor import DoneHook, LocalExecutor, in_job_order

J = TypeVar("J")
R = TypeVar("R")


def _init_worker(numba_threads: int) -> None:
    import numba

    numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def _call(blob: bytes) -> Any:
    fn, job = pickle.loads(blob)
    return fn(job)


def default_threads(workers: int) -> int:
    """numba threads per worker: this machine's CPUs shared among ``workers``, at least 1."""
    return max(1, (os.cpu_count() or 1) // workers)


class ProcessExecutor:
    """Jobs on ``workers`` spawned processes, at most ``max_pending`` submitted ahead.

    Args:
        workers: worker processes (at least 1); each runs numba on :func:`default_threads`.
        max_pending: jobs submitted ahead of the results yielded (bounds what is held).
    """

    def __init__(self, workers: int, max_pending: int = 64) -> None:
        if workers < 1:
            raise ValueError(f"workers: need at least one, got {workers}")
        self.max_pending = max(max_pending, workers)
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(default_threads(workers),),
        )

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], on_done: DoneHook | None = None
    ) -> Iterator[R]:
        """Submit the jobs (``max_pending`` ahead), yield their results in job order;
        ``on_done(i)`` as each finishes. A lone job runs in this process: a worker would only
        add the start-up and the round trip (the on-policy rounds fly one shard per round)."""
        if len(jobs) == 1:
            yield from LocalExecutor().map(fn, jobs, on_done)
            return
        yield from in_job_order(
            len(jobs),
            self.max_pending,
            lambda i: self._pool.submit(_call, cloudpickle.dumps((fn, jobs[i]))),
            lambda futs: list(cf.wait(futs, return_when=cf.FIRST_COMPLETED).done),
            self._result,
            on_done,
        )

    def _result(self, fut: cf.Future[Any], i: int) -> Any:
        try:
            return fut.result()
        except ImpcError as exc:  # the worker's one-line error, as this process would raise it
            raise exc.with_traceback(None) from None
        except BrokenProcessPool:
            raise ImpcError(f"processes: shard {i} lost (a worker process died)") from None

    def close(self) -> None:
        """Stop the workers (a pending job is cancelled)."""
        self._pool.shutdown(wait=True, cancel_futures=True)


__all__ = ["ProcessExecutor", "default_threads"]
