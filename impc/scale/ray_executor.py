"""Shards as Ray tasks: the only module of the project that imports Ray.

Each job is one task (``num_cpus`` per task, and as many numba threads; ``max_retries``
reruns when its worker process dies); at most ``max_pending`` tasks are in flight, results
are collected as they finish and yielded in job order, so the driver holds few results at
once. Before connecting, the head's address is probed over TCP for ``connect_timeout_s``:
an unreachable head is a one-line :class:`~impc.errors.ImpcError`, not a hang. Workers
import the project from their own environment (``PYTHONPATH`` of ``ray start``, or the
installed package): docs/SCALE.md.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import ray
import ray.exceptions

from impc.errors import ImpcError
from impc.scale.config import ExecutorConfig
from impc.scale.executor import DoneHook, in_job_order

J = TypeVar("J")
R = TypeVar("R")


def _call(fn: Callable[[Any], Any], job: Any) -> Any:
    return fn(job)


def _host_port(address: str) -> tuple[str, int]:
    host, _, port = address.removeprefix("ray://").rpartition(":")
    return host, int(port)


def _resolve(address: str) -> str:
    """``auto``: the address of the cluster ``ray start`` left on this machine."""
    if address != "auto":
        return address
    from ray._private.services import canonicalize_bootstrap_address

    try:
        found = canonicalize_bootstrap_address("auto")
    except ConnectionError:
        found = None
    if not found:
        raise ImpcError("executor.address auto: no Ray cluster started on this machine")
    return str(found)


def probe(address: str, timeout_s: float) -> None:
    """Raise a one-line error unless a TCP connection to ``address`` opens in ``timeout_s``."""
    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else exc.strerror or str(exc)
        raise ImpcError(
            f"executor.address {address}: Ray head unreachable ({reason}, "
            f"connect_timeout_s {timeout_s:g})"
        ) from None


class RayExecutor:
    """Jobs as Ray tasks on the cluster ``cfg.address`` names (or an embedded Ray).

    Args:
        cfg: the executor settings (``kind: ray``).
    """

    def __init__(self, cfg: ExecutorConfig) -> None:
        self.cfg = cfg
        if ray.is_initialized():
            ray.shutdown()
        # numba's kernels (prange) would otherwise start a thread per core of the node
        env = {"env_vars": {"NUMBA_NUM_THREADS": str(max(1, int(cfg.num_cpus)))}}
        if cfg.address is None:
            ray.init(num_cpus=cfg.embedded_cpus, include_dashboard=False,
                     configure_logging=False, runtime_env=env)  # fmt: skip
        else:
            address = _resolve(cfg.address)
            probe(address, cfg.connect_timeout_s)
            ray.init(address=address, configure_logging=False, runtime_env=env)
        self._task = ray.remote(_call).options(
            num_cpus=cfg.num_cpus, max_retries=cfg.max_retries, retry_exceptions=False
        )

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], on_done: DoneHook | None = None
    ) -> Iterator[R]:
        """Submit the jobs (``max_pending`` ahead), yield their results in job order."""
        fn_ref = ray.put(fn)
        yield from in_job_order(
            len(jobs),
            self.cfg.max_pending,
            lambda i: self._task.remote(fn_ref, jobs[i]),
            lambda refs: ray.wait(refs, num_returns=1)[0],
            self._get,
            on_done,
        )

    def _get(self, ref: ray.ObjectRef[Any], i: int) -> Any:
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            cause = exc.cause
            if isinstance(cause, ImpcError):
                raise ImpcError(str(cause).splitlines()[0]) from None
            raise ImpcError(f"ray: shard {i} failed: {type(cause).__name__}: {cause}") from None
        except ray.exceptions.RayError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise ImpcError(
                f"ray: shard {i} lost after {self.cfg.max_retries} retries "
                f"({type(exc).__name__}: {first})"
            ) from None

    def close(self) -> None:
        """Disconnect from the cluster (an embedded Ray is stopped)."""
        ray.shutdown()


__all__ = ["RayExecutor", "probe"]
