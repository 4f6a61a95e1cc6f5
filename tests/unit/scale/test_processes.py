"""The process-pool executor: results in job order whatever order the workers finish in,
closures travel, a worker's one-line error is raised as such, a dead worker is a one-line
error, and a lone job runs in this process."""

from __future__ import annotations

import os
import time

import pytest

from impc.errors import ConfigError, ImpcError
from impc.scale.config import ExecutorConfig
from impc.scale.executor import open_executor
from impc.scale.processes import ProcessExecutor, default_threads


def _slow_square(x: int) -> tuple[int, int]:
    time.sleep(0.3 if x == 0 else 0.0)  # job 0 finishes last
    return x * x, os.getpid()


def _fail_on_two(x: int) -> int:
    if x == 2:
        raise ConfigError("no such scenario 'gale'", "/params.yaml")
    return x


def _die(x: int) -> int:
    if x == 1:
        os._exit(3)
    return x


def test_results_come_in_job_order_from_other_processes() -> None:
    done: list[int] = []
    ex = ProcessExecutor(2)
    try:
        out = list(ex.map(_slow_square, list(range(6)), done.append))
        offset = 5
        shifted = list(ex.map(lambda x: x + offset, [1, 2, 3]))  # a closure: cloudpickle
    finally:
        ex.close()
    assert [sq for sq, _ in out] == [0, 1, 4, 9, 16, 25]
    assert sorted(done) == list(range(6))
    assert done[-1] == 0  # reported when it finished, not when it was yielded
    assert os.getpid() not in {pid for _, pid in out}
    assert shifted == [6, 7, 8]


def test_a_lone_job_runs_here() -> None:
    ex = ProcessExecutor(2)
    try:
        ((sq, pid),) = list(ex.map(_slow_square, [3]))
    finally:
        ex.close()
    assert (sq, pid) == (9, os.getpid())


def test_a_workers_error_is_raised_as_its_one_line_error() -> None:
    with (
        open_executor(ExecutorConfig(kind="processes", workers=2)) as ex,
        pytest.raises(ConfigError) as err,
    ):
        list(ex.map(_fail_on_two, list(range(4))))
    assert str(err.value) == "/params.yaml: no such scenario 'gale'"


def test_a_dead_worker_is_a_one_line_error() -> None:
    with (
        open_executor(ExecutorConfig(kind="processes", workers=2)) as ex,
        pytest.raises(ImpcError) as err,
    ):
        list(ex.map(_die, list(range(3))))
    assert "a worker process died" in str(err.value)
    assert "\n" not in str(err.value)


def test_threads_share_the_cpus_among_the_workers() -> None:
    n = os.cpu_count() or 1
    assert default_threads(1) == n
    assert default_threads(n) == 1
    assert default_threads(4 * n) == 1
    with pytest.raises(ValueError, match="workers"):
        ProcessExecutor(0)
