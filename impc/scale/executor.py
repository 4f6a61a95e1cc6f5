"""The executor seam: run a stage's shard jobs here or elsewhere, results in job order.

A job is one shard's inputs (picklable); ``fn`` a module-level function of one job (so a
Ray worker imports it from the same code). :class:`LocalExecutor` calls ``fn`` on each job
in this process, in order: the stages' default path, with nothing imported from Ray.
:func:`open_executor` builds the executor an :class:`~impc.scale.config.ExecutorConfig`
names; the process pool lives in :mod:`impc.scale.processes` and the Ray one in
:mod:`impc.scale.ray_executor`, each imported only when asked for.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Protocol, TypeVar

from impc.scale.config import ExecutorConfig

J = TypeVar("J")
R = TypeVar("R")
H = TypeVar("H")  # a handle of a submitted job (a future, a Ray object ref)

DoneHook = Callable[[int], None]
"""Called with a job's index once its result is in (any order)."""


class Executor(Protocol):
    """Runs ``fn`` over jobs and yields the results in job order."""

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], on_done: DoneHook | None = None
    ) -> Iterator[R]:
        """``fn(job)`` for every job, yielded in job order; ``on_done(i)`` as each finishes."""
        ...

    def close(self) -> None:
        """Release what the executor holds (a cluster connection)."""
        ...


class LocalExecutor:
    """Every job in this process, one after the other (today's single-process path)."""

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], on_done: DoneHook | None = None
    ) -> Iterator[R]:
        """``fn(job)`` for every job in order; ``on_done(i)`` after each."""
        for i, job in enumerate(jobs):
            out = fn(job)
            if on_done is not None:
                on_done(i)
            yield out

    def close(self) -> None:
        """Nothing to release."""


def in_job_order(
    n_jobs: int,
    max_pending: int,
    submit: Callable[[int], H],
    wait: Callable[[list[H]], list[H]],
    result: Callable[[H, int], R],
    on_done: DoneHook | None = None,
) -> Iterator[R]:
    """The results of jobs ``0 .. n_jobs - 1`` in job order, however they finish.

    ``submit(i)`` starts job ``i`` (at most ``max_pending`` in flight), ``wait(handles)``
    blocks until at least one has finished and returns those, ``result(handle, i)`` fetches
    job ``i``'s result (raising its error); ``on_done(i)`` is called as each finishes.
    """
    pending: dict[H, int] = {}
    ready: dict[int, R] = {}
    nxt_submit = nxt_yield = 0
    while nxt_yield < n_jobs:
        while nxt_submit < n_jobs and len(pending) < max_pending:
            pending[submit(nxt_submit)] = nxt_submit
            nxt_submit += 1
        if nxt_yield not in ready:
            for h in sorted(wait(list(pending)), key=pending.__getitem__):
                i = pending.pop(h)
                ready[i] = result(h, i)
                if on_done is not None:
                    on_done(i)
            continue
        yield ready.pop(nxt_yield)
        nxt_yield += 1


@contextlib.contextmanager
def open_executor(cfg: ExecutorConfig | None = None) -> Iterator[Executor]:
    """The executor ``cfg`` names (default local), closed when the block ends."""
    cfg = cfg or ExecutorConfig()
    ex: Executor
    if cfg.kind == "local":
        ex = LocalExecutor()
    elif cfg.kind == "processes":
        from impc.scale.processes import ProcessExecutor

        ex = ProcessExecutor(cfg.workers, cfg.max_pending)
    else:
        from impc.scale.ray_executor import RayExecutor

        ex = RayExecutor(cfg)
    try:
        yield ex
    finally:
        ex.close()


__all__ = ["DoneHook", "Executor", "LocalExecutor", "in_job_order", "open_executor"]
