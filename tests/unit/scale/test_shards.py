"""Shards: a function of the plan's flight indices only; their union is the plan; one shard
or three fly the same bits with a batch-invariant controller, the MPC to the last bits."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from impc.control.mpc import MPCConfig
from impc.control.pd import PDAttitudeController
from impc.dynamics.vehicle import VehicleParams
from impc.scale.executor import LocalExecutor
from impc.scale.jobs import MPCBatch, fly_mpc_batch
from impc.scale.shards import shard_indices
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import SimResult, fly
from impc.sim.wind import WindKind

TRUTH = VehicleParams()


@given(
    st.lists(st.sampled_from([0.4, 1.0, 5.0]), min_size=0, max_size=60),
    st.integers(min_value=1, max_value=9),
)
def test_shards_partition_the_plan_by_duration_in_index_order(keys: list[float], size: int) -> None:
    shards = shard_indices(keys, size)
    flat = [i for s in shards for i in s]
    assert sorted(flat) == list(range(len(keys)))  # union is the whole, no flight twice
    for s in shards:
        assert 1 <= len(s) <= size
        assert len({keys[i] for i in s}) == 1  # one duration per shard (one batch)
        assert list(s) == sorted(s)
    # only the last shard of each duration may be short
    for k in set(keys):
        lens = [len(s) for s in shards if keys[s[0]] == k]
        assert all(n == size for n in lens[:-1])


@given(st.lists(st.sampled_from([0.4, 1.0]), min_size=1, max_size=40), st.integers(1, 7))
def test_a_shard_is_fixed_by_its_flights_not_by_what_follows(keys: list[float], size: int) -> None:
    # Appending flights of a new duration never changes the shards already cut: a shard's
    # content (and so its seeds, DESIGN §2) is fixed by the indices it holds.
    before = shard_indices(keys, size)
    after = shard_indices([*keys, 9.0, 9.0], size)
    assert after[: len(before)] == before
    n = len(keys)
    assert after[len(before) :] == ([(n, n + 1)] if size >= 2 else [(n,), (n + 1,)])


def test_no_size_is_one_shard_per_duration_and_bad_size_is_an_error() -> None:
    assert shard_indices([5.0, 1.0, 5.0, 1.0, 5.0]) == [(0, 2, 4), (1, 3)]
    with pytest.raises(ValueError, match="at least one flight"):
        shard_indices([1.0], 0)


def _digest(r: SimResult, i: int) -> str:
    h = hashlib.sha256()
    for a in (r.gt_state, r.gyro_rad_s, r.accel_m_s2, r.estimate, r.control, r.disturbance):
        h.update(np.ascontiguousarray(a[i]).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class _PDBatch:
    flights: tuple[FlightSpec, ...]


def _fly_pd(job: _PDBatch) -> SimResult:
    return fly(list(job.flights), PDAttitudeController(TRUTH), TRUTH, SimConfig())


TILT = Scenario(name="tilt", duration_s=0.3, initial_euler_deg=(15.0, -10.0, 5.0))
GUST = TILT.model_copy(
    update={"wind": WindSpec(kind=WindKind.STEP, speed_m_s=12.0, start_s=0.1, duration_s=0.1)}
)
FLIGHTS = [FlightSpec(TILT, 3), FlightSpec(GUST, 7), FlightSpec(TILT, 11)]


def _cut(size: int) -> list[tuple[int, ...]]:
    return shard_indices([f.scenario.duration_s for f in FLIGHTS], size)


def test_one_shard_and_three_shards_fly_the_same_bits() -> None:
    # With a batch-invariant controller (PD) the cut does not show in the flights at all.
    done: list[int] = []
    (one,) = LocalExecutor().map(_fly_pd, [_PDBatch(tuple(FLIGHTS))])
    jobs = [_PDBatch(tuple(FLIGHTS[i] for i in s)) for s in _cut(1)]
    three = list(LocalExecutor().map(_fly_pd, jobs, done.append))
    assert done == [0, 1, 2]  # results and progress in shard order
    assert [_digest(one, i) for i in range(3)] == [_digest(r, 0) for r in three]
    assert _digest(one, 0) != _digest(one, 2)  # different seeds fly different noise
    assert one.control.shape == (3, 15, 4)  # 0.3 s at 50 Hz


def test_the_mpc_differs_across_cuts_only_in_the_last_bits() -> None:
    # The MPC's batched torch set-up is not bit-invariant in the batch size (measured: 7e-15
    # N from the first warm-started step). That is why the cut is a param (batch_size) fixed
    # by the flight indices and never by the number of workers: the same cut flies the same
    # bits on every executor (tests/integration/test_ray_cluster.py).
    believed, mpc, sim = TRUTH.scaled(1.5, 1.5), MPCConfig(horizon=5), SimConfig()

    def jobs(size: int) -> list[MPCBatch]:
        return [MPCBatch(tuple(FLIGHTS[i] for i in s), believed, mpc, TRUTH, sim)
                for s in _cut(size)]  # fmt: skip

    (one,) = LocalExecutor().map(fly_mpc_batch, jobs(3))
    (again,) = LocalExecutor().map(fly_mpc_batch, jobs(3))
    three = list(LocalExecutor().map(fly_mpc_batch, jobs(1)))
    assert [_digest(one, i) for i in range(3)] == [_digest(again, i) for i in range(3)]
    for i, r in enumerate(three):
        assert np.abs(one.control[i] - r.control[0]).max() < 1e-12  # newtons
        assert np.abs(one.gt_state[i] - r.gt_state[0]).max() < 1e-12
