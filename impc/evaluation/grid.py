"""Fly variants through scenario cells, ten seeds each, batched, and score every flight."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import polars as pl
from torch import Tensor

from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.variants import Flyable
from impc.metrics.flight import flight_metrics
from impc.scale.executor import DoneHook, Executor, LocalExecutor
from impc.scale.shards import shard_indices
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import Controller, Estimator, EstimatorFactory, SimResult, fly

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Cell:
    """One cell of a table: a scenario family (``kind``) at one ``level`` (deg or m/s)."""

    kind: str
    level: float
    scenario: Scenario


def eval_seed(stage_seed: int, cell_index: int, k: int) -> int:
    """Seed of the k-th flight of a cell; stream 2 is disjoint from generate's 0 and 1."""
    ss = np.random.SeedSequence([stage_seed, 2, cell_index, k])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def with_speed(template: Scenario, speed_m_s: float) -> Scenario:
    """``template`` with its wind speed replaced (for the sweep)."""
    wind = WindSpec.model_validate({**template.wind.model_dump(), "speed_m_s": speed_m_s})
    return template.model_copy(update={"wind": wind, "name": f"{template.name}@{speed_m_s:g}"})


def duration_batches(
    cells: Sequence[Cell], stage_seed: int, seeds_per_cell: int
) -> Iterator[tuple[list[int], list[FlightSpec]]]:
    """The cells grouped by flight duration (one batch each): their indices and flights,
    ``seeds_per_cell`` per cell in cell order, seeded by the cell's index in the grid."""
    by_duration: dict[float, list[int]] = {}
    for i, c in enumerate(cells):
        by_duration.setdefault(c.scenario.duration_s, []).append(i)
    for idx in by_duration.values():
        specs = [
            FlightSpec(cells[i].scenario, eval_seed(stage_seed, i, k))
            for i in idx
            for k in range(seeds_per_cell)
        ]
        yield idx, specs


@dataclass(frozen=True)
class VariantBatch:
    """One shard of the grid: one variant over one duration batch of cells × seeds."""

    flyable: Flyable
    flights: tuple[FlightSpec, ...]
    truth: VehicleParams
    sim: SimConfig


def fly_variant_batch(job: VariantBatch) -> SimResult:
    """Fly one :class:`VariantBatch` with a fresh controller of its variant."""
    return fly(list(job.flights), job.flyable.make_controller(), job.truth, job.sim,
               estimator=job.flyable.estimator)  # fmt: skip


def fly_cells(
    flyables: Sequence[Flyable],
    cells: Sequence[Cell],
    seeds_per_cell: int,
    truth: VehicleParams,
    sim: SimConfig,
    stage_seed: int,
    keep: Callable[[Cell], bool] = lambda c: False,
    shard_flights: int | None = None,
    executor: Executor | None = None,
    on_done: DoneHook | None = None,
) -> list[tuple[pl.DataFrame, dict[tuple[str, float], SimResult]]]:
    """Fly every cell × seed with each variant and score the flights.

    Shards (per variant, in order: each duration batch cut every ``shard_flights`` flights,
    None: uncut) run on ``executor`` (default: this process); ``on_done`` is called with a
    shard's index as it finishes. The cut depends on the params only, never the executor.

    Returns:
        Per variant: one row per flight (variant, kind, level, seed and the DESIGN §5
        metrics), and the simulation results of the cells ``keep`` selects (for figures).
    """
    batches = list(duration_batches(cells, stage_seed, seeds_per_cell))
    cuts = [shard_indices([0] * len(specs), shard_flights) for _, specs in batches]
    jobs = [VariantBatch(fl, tuple(specs[b] for b in cut), truth, sim)
            for fl in flyables for (_, specs), bc in zip(batches, cuts, strict=True)
            for cut in bc]  # fmt: skip
    results = (executor or LocalExecutor()).map(fly_variant_batch, jobs, on_done)
    out: list[tuple[pl.DataFrame, dict[tuple[str, float], SimResult]]] = []
    for flyable in flyables:
        rows: list[dict[str, Any]] = []
        kept: dict[tuple[str, float], SimResult] = {}
        for (idx, specs), bc in zip(batches, cuts, strict=True):
            parts = [next(results) for _ in bc]
            res = parts[0] if len(parts) == 1 else _concat(parts)
            for j, i in enumerate(idx):
                c = cells[i]
                for k in range(seeds_per_cell):
                    b = j * seeds_per_cell + k
                    m = flight_metrics(res, b)
                    rows.append({
                        "variant": flyable.variant.value, "kind": c.kind, "level": float(c.level),
                        "seed": specs[b].seed, **m.as_dict(),
                    })  # fmt: skip
                if keep(c):
                    sl = slice(j * seeds_per_cell, (j + 1) * seeds_per_cell)
                    kept[(c.kind, float(c.level))] = _subset(res, sl)
        out.append((pl.DataFrame(rows), kept))
    return out


def _concat(parts: Sequence[SimResult]) -> SimResult:
    """Shards of one duration batch (consecutive flights) as one result."""
    first = parts[0]

    def cat(name: str) -> F64:
        return np.concatenate([getattr(p, name) for p in parts])

    return SimResult(
        t_gt_ns=first.t_gt_ns, t_imu_ns=first.t_imu_ns, t_ctrl_ns=first.t_ctrl_ns,
        gt_state=cat("gt_state"), gyro_rad_s=cat("gyro_rad_s"), accel_m_s2=cat("accel_m_s2"),
        estimate=cat("estimate"), control=cat("control"), disturbance=cat("disturbance"),
        lost=np.concatenate([p.lost for p in parts]), lost_time_s=cat("lost_time_s"),
        gyro_cov=first.gyro_cov, accel_cov=first.accel_cov,
    )  # fmt: skip


def _subset(res: SimResult, sl: slice) -> SimResult:
    return SimResult(
        t_gt_ns=res.t_gt_ns, t_imu_ns=res.t_imu_ns, t_ctrl_ns=res.t_ctrl_ns,
        gt_state=res.gt_state[sl], gyro_rad_s=res.gyro_rad_s[sl], accel_m_s2=res.accel_m_s2[sl],
        estimate=res.estimate[sl], control=res.control[sl], disturbance=res.disturbance[sl],
        lost=res.lost[sl], lost_time_s=res.lost_time_s[sl], gyro_cov=res.gyro_cov,
        accel_cov=res.accel_cov,
    )  # fmt: skip


class _TimedController:
    def __init__(self, inner: Controller, clock: list[float]) -> None:
        self.inner, self.clock = inner, clock

    def reset(self, batch: int) -> None:
        self.inner.reset(batch)

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        t0 = time.perf_counter()
        out = self.inner(t_s, x_est)
        self.clock.append(time.perf_counter() - t0)
        return out


class _TimedEstimator:
    def __init__(self, inner: Estimator, clock: list[float]) -> None:
        self.inner, self.clock = inner, clock

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        t0 = time.perf_counter()
        self.inner.update_block(gyro, accel, dt_s)
        self.clock.append(time.perf_counter() - t0)

    def state12(self) -> F64:
        t0 = time.perf_counter()
        out = self.inner.state12()
        self.clock[-1 if self.clock else 0 :] = [
            (self.clock[-1] if self.clock else 0.0) + time.perf_counter() - t0
        ]
        return out


def step_runtime_ms(
    flyable: Flyable, scenario: Scenario, truth: VehicleParams, sim: SimConfig, seed: int
) -> tuple[float, float]:
    """Median controller and estimator time per 50 Hz control step for one flight, ms."""
    ctrl_clock: list[float] = []
    est_clock: list[float] = []
    base: EstimatorFactory | None = flyable.estimator

    def est_factory(R: F64, v: F64, p: F64) -> Estimator:
        from impc.estimation.strapdown_fast import FastStrapdown

        inner = base(R, v, p) if base is not None else FastStrapdown(R, v, p, truth.gravity_m_s2)
        return _TimedEstimator(inner, est_clock)

    fly([FlightSpec(scenario, seed)], _TimedController(flyable.make_controller(), ctrl_clock),
        truth, sim, estimator=est_factory)  # fmt: skip
    warm = ctrl_clock[5:] or ctrl_clock
    # est_clock alternates state12 / update_block calls: two entries per control step.
    per_step = np.add.reduceat(np.asarray(est_clock), np.arange(0, len(est_clock), 2))
    return 1e3 * float(np.median(warm)), 1e3 * float(np.median(per_step))


__all__ = [
    "Cell",
    "VariantBatch",
    "duration_batches",
    "eval_seed",
    "fly_cells",
    "fly_variant_batch",
    "step_runtime_ms",
    "with_speed",
]
