"""Fly variants through scenario cells, ten seeds each, batched, and score every flight."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import polars as pl
from torch import Tensor

from impc.arrays import F64
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.stacked import StackedController, stacked_estimator
from impc.evaluation.variants import Flyable
from impc.metrics.flight import flight_metrics
from impc.scale.executor import DoneHook, Executor, LocalExecutor
from impc.scale.shards import shard_indices
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.loop import fly_plant
from impc.sim.plant import Controller, Estimator, EstimatorFactory, PlantFactory, SimResult
from impc.sim.scenario import Scenario, WindSpec, load_scenario
from impc.sim.simulator import fly, rigid_body_plant


@dataclass(frozen=True)
class Cell:
    """One cell of a table: a scenario family (``kind``) at one ``level`` (deg or m/s).

    ``seed_index``: the index its flights are seeded by (None: its position in the list
    flown), so a subset of a grid can repeat the grid's own flights.
    """

    kind: str
    level: float
    scenario: Scenario
    seed_index: int | None = None


def table_cells(
    initial: Sequence[str], impulse: Sequence[str], step: Sequence[str], scenarios_dir: Path
) -> list[Cell]:
    """The cells of Tables 1-2 from scenario names (``<scenarios_dir>/<name>.yaml``): level
    = the initial roll (deg) or the gust speed (m/s)."""
    cells: list[Cell] = []
    for kind, names in (("initial", initial), ("impulse", impulse), ("step", step)):
        for name in names:
            sc = load_scenario(Path(scenarios_dir) / f"{name}.yaml")
            level = sc.initial_euler_deg[0] if kind == "initial" else sc.wind.speed_m_s
            cells.append(Cell(kind, float(level), sc))
    return cells


def shard_count(cells: Sequence[Cell], seeds: int, shard_flights: int | None) -> int:
    """Shards one variant's ``seeds`` flights per cell of ``cells`` are flown in (one batch
    per duration, cut into ``shard_flights``): the total of a progress bar."""
    sizes = Counter(c.scenario.duration_s for c in cells)
    return sum(len(shard_indices([0] * (n * seeds), shard_flights)) for n in sizes.values())


def eval_seed(stage_seed: int, cell_index: int, k: int) -> int:
    """Seed of the k-th flight of a cell; stream 2 is disjoint from generate's 0 and 1."""
    ss = np.random.SeedSequence([stage_seed, 2, cell_index, k])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def with_speed(template: Scenario, speed_m_s: float) -> Scenario:
    """``template`` with its wind speed replaced (for the sweep)."""
    wind = WindSpec.model_validate({**template.wind.model_dump(), "speed_m_s": speed_m_s})
    return template.model_copy(update={"wind": wind, "name": f"{template.name}@{speed_m_s:g}"})


def _seed_index(cell: Cell, position: int) -> int:
    return position if cell.seed_index is None else cell.seed_index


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
            FlightSpec(cells[i].scenario, eval_seed(stage_seed, _seed_index(cells[i], i), k))
            for i in idx
            for k in range(seeds_per_cell)
        ]
        yield idx, specs


class GridPlant(Protocol):
    """A plant the grid flies, and what its flights' rows carry besides the metrics.

    ``stacked``: every variant of a shard in one batch (each on its own slice; RotorPy,
    whose batched dynamics cost little more for 500 vehicles than for 50), else one shard
    per variant. ``label``: the leading columns of every row (e.g. the airframe).
    """

    @property
    def stacked(self) -> bool:
        """Every variant of a shard in one batch."""

    @property
    def label(self) -> dict[str, Any]:
        """The leading columns of every row."""

    def factory(self, sim: SimConfig) -> PlantFactory:
        """The plant factory under ``sim``."""

    def extra_columns(
        self, res: SimResult, specs: Sequence[FlightSpec], sim: SimConfig
    ) -> list[dict[str, Any]]:
        """Trailing columns of each flight of ``res`` (``specs``: one variant's flights)."""


@dataclass(frozen=True)
class RigidBodyGrid:
    """Our simulator flying ``truth``: one shard per variant, no extra columns."""

    truth: VehicleParams
    stacked: bool = False
    label: dict[str, Any] = field(default_factory=dict)

    def factory(self, sim: SimConfig) -> PlantFactory:
        """:func:`~impc.sim.simulator.rigid_body_plant` of the truth."""
        return rigid_body_plant(self.truth, sim)

    def extra_columns(
        self, res: SimResult, specs: Sequence[FlightSpec], sim: SimConfig
    ) -> list[dict[str, Any]]:
        """None."""
        return [{} for _ in range(len(res.lost))]


@dataclass(frozen=True)
class CellBatch:
    """One shard of the grid: variants (one, or all when stacked) over cells × seeds."""

    flyables: tuple[Flyable, ...]
    flights: tuple[FlightSpec, ...]
    plant: GridPlant
    sim: SimConfig


def fly_cell_batch(job: CellBatch) -> SimResult:
    """Fly one :class:`CellBatch` with fresh controllers (stacked: every variant at once)."""
    specs = list(job.flights)
    if job.plant.stacked:
        n = len(specs)
        ctrl: Controller = StackedController([(fl.make_controller(), n) for fl in job.flyables])
        est: EstimatorFactory | None = stacked_estimator([(fl.estimator, n) for fl in job.flyables])
        specs = specs * len(job.flyables)
    else:
        (fl,) = job.flyables
        ctrl, est = fl.make_controller(), fl.estimator
    return fly_plant(specs, job.plant.factory(job.sim), ctrl, job.sim, est)


Rows = list[dict[str, Any]]
Flown = tuple[list[list[Rows]], list[dict[tuple[str, float], SimResult]]]
"""Per variant: its rows per duration batch, and its kept cells' results."""


def fly_grid(
    fleets: Sequence[tuple[GridPlant, Sequence[Flyable]]],
    sim: SimConfig,
    cells: Sequence[Cell],
    seeds_per_cell: int,
    stage_seed: int,
    *,
    keep: Callable[[Cell], bool] = lambda c: False,
    shard_flights: int | None = None,
    executor: Executor | None = None,
    on_done: DoneHook | None = None,
) -> list[Flown]:
    """Fly every cell × seed with each (plant, variants) and score the flights.

    Shards (per plant in order; stacked: per duration batch, else per variant and duration
    batch; each duration batch cut every ``shard_flights`` flights, None: uncut) run on
    ``executor`` (default: this process); ``on_done`` is called with a shard's index as it
    finishes. The cut depends on the params only, never the executor.

    Returns:
        Per plant: per variant, one row per flight (the plant's label, variant, kind, level,
        seed, the DESIGN §5 metrics, the plant's extra columns) per duration batch, and the
        simulation results of the cells ``keep`` selects (for figures).
    """
    batches = list(duration_batches(cells, stage_seed, seeds_per_cell))
    cuts = [shard_indices([0] * len(specs), shard_flights) for _, specs in batches]
    groups: list[tuple[int, GridPlant, int, tuple[Flyable, ...]]] = []  # fleet, first variant
    for f, (gp, fls) in enumerate(fleets):
        if gp.stacked:
            groups.append((f, gp, 0, tuple(fls)))
        else:
            groups += [(f, gp, v, (fl,)) for v, fl in enumerate(fls)]
    jobs = [CellBatch(members, tuple(specs[b] for b in cut), gp, sim)
            for _, gp, _, members in groups for (_, specs), bc in zip(batches, cuts, strict=True)
            for cut in bc]  # fmt: skip
    results = (executor or LocalExecutor()).map(fly_cell_batch, jobs, on_done)
    out: list[Flown] = [([[] for _ in fls], [{} for _ in fls]) for _, fls in fleets]
    for f, gp, v0, members in groups:
        rows, kept = out[f]
        for (idx, specs), bc in zip(batches, cuts, strict=True):
            parts = [next(results) for _ in bc]
            res = parts[0] if len(parts) == 1 else _concat(parts)
            extra = gp.extra_columns(res, specs, sim)
            for m, flyable in enumerate(members):
                v = v0 + m
                rows[v].append(_rows(res, m * len(specs), flyable, gp.label, extra, cells,
                                     idx, specs, seeds_per_cell))  # fmt: skip
                for j, i in enumerate(idx):
                    if keep(cells[i]):
                        sl = slice(m * len(specs) + j * seeds_per_cell,
                                   m * len(specs) + (j + 1) * seeds_per_cell)  # fmt: skip
                        kept[v][(cells[i].kind, float(cells[i].level))] = _subset(res, sl)
    return out


def _rows(
    res: SimResult, b0: int, flyable: Flyable, label: dict[str, Any], extra: list[dict[str, Any]],
    cells: Sequence[Cell], idx: Sequence[int], specs: Sequence[FlightSpec], seeds_per_cell: int,
) -> Rows:  # fmt: skip
    """The rows of one variant's flights ``b0 + j`` (``specs[j]``) of ``res``; the learned
    IMU's fall-back rate (NaN for a variant without one)."""
    rows: Rows = []
    n = len(specs)
    rate = np.full(n, np.nan)
    if flyable.fallback_rate is not None:
        dt_s = float(np.diff(res.t_imu_ns[:2])[0]) / 1e9 if len(res.t_imu_ns) > 1 else 0.0
        rate = flyable.fallback_rate(res.gyro_rad_s[b0 : b0 + n], res.accel_m_s2[b0 : b0 + n], dt_s)
    for j, f in enumerate(specs):
        c, b = cells[idx[j // seeds_per_cell]], b0 + j
        rows.append({
            **label, "variant": flyable.variant.value, "kind": c.kind, "level": float(c.level),
            "seed": f.seed, **flight_metrics(res, b).as_dict(),
            "fallback_rate": float(rate[j]), **extra[b],
        })  # fmt: skip
    return rows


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
    """:func:`fly_grid` in our simulator flying ``truth``.

    Returns:
        Per variant: one row per flight (variant, kind, level, seed and the DESIGN §5
        metrics), and the simulation results of the cells ``keep`` selects (for figures).
    """
    ((rows, kept),) = fly_grid([(RigidBodyGrid(truth), flyables)], sim, cells, seeds_per_cell,
                               stage_seed, keep=keep, shard_flights=shard_flights,
                               executor=executor, on_done=on_done)  # fmt: skip
    return [(pl.DataFrame([r for batch in per for r in batch]), k)
            for per, k in zip(rows, kept, strict=True)]  # fmt: skip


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
    "CellBatch",
    "Flown",
    "GridPlant",
    "RigidBodyGrid",
    "Rows",
    "duration_batches",
    "eval_seed",
    "fly_cell_batch",
    "fly_cells",
    "fly_grid",
    "shard_count",
    "step_runtime_ms",
    "with_speed",
]
