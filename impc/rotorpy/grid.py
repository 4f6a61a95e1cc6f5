"""The scenario grid flown in RotorPy: every variant of a cell in one batched plant.

All variants × cells × seeds of one airframe fly as one RotorPy batch (RotorPy's batched
dynamics cost little more for 500 vehicles than for 50); each variant's controller and
estimator see only their own slice of it (:class:`StackedController`,
:func:`stacked_estimator`). Flight seeds are those of our grid (:func:`eval_seed` of the
cell's index), so a cell's flights in RotorPy and in ours share their IMU unit and turn-on
biases.

On an airframe other than the Iris the variants are not retrained: each MPC believes the new
airframe with the *relative* error its parameters have on the Iris (:func:`transfer`; for
the initial guess that is the guess factor again), the denoisers are the Iris-trained ones,
and PPO (whose actions are Iris-sized wrenches) is not flown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import polars as pl
import torch
from torch import Tensor

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.strapdown_fast import FastStrapdown
from impc.evaluation.grid import Cell, duration_batches
from impc.evaluation.variants import Flyable
from impc.metrics.flight import flight_metrics
from impc.rotorpy.plant import fly_rotorpy, scenario_wind
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.rotorpy.vehicle import Airframe
from impc.rotorpy.wind import RotorPyWind, dryden, sample_wind
from impc.scale.executor import DoneHook, Executor, LocalExecutor
from impc.sim.config import FlightSpec, ImuSource, SimConfig
from impc.sim.simulator import Controller, Estimator, EstimatorFactory, SimResult

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DrydenSpec:
    """Dryden turbulence of a ``dryden`` cell (RotorPy's ``DrydenGust``)."""

    sigma: float
    altitude_m: float


def transfer(believed: VehicleParams, truth: VehicleParams, other: VehicleParams) -> VehicleParams:
    """``other`` believed with the relative error ``believed`` has about ``truth``.

    Mass: ``m_o · m̂ / m``. Inertia: ``D Ĵ D`` with ``D = diag(√(J_o,ii / J_ii))``, which
    scales each principal moment by the same ratio and keeps Ĵ's normalised cross terms (and
    positive definiteness). Rotors are ``other``'s.
    """
    D = np.sqrt(np.diag(np.asarray(other.inertia_kgm2)) / np.diag(np.asarray(truth.inertia_kgm2)))
    J = np.diag(D) @ np.asarray(believed.inertia_kgm2) @ np.diag(D)
    J = 0.5 * (J + J.T)
    inertia = tuple(tuple(float(v) for v in row) for row in J)
    return other.with_rigid_body(other.mass_kg * believed.mass_kg / truth.mass_kg, inertia)  # type: ignore[arg-type]


def on_airframe(fl: Flyable, af: Airframe, truth: VehicleParams, mpc: MPCConfig) -> Flyable | None:
    """``fl`` (built for ``truth``) for airframe ``af``; None where it cannot fly it (PPO)."""
    if af.vehicle == truth:
        return fl
    if fl.believed is None:
        return None
    believed = transfer(fl.believed, truth, af.vehicle)
    return Flyable(fl.variant, lambda: MPCController(believed, mpc), fl.estimator, believed)


class StackedController:
    """Several controllers over consecutive slices of one batch."""

    def __init__(self, parts: Sequence[tuple[Controller, int]]) -> None:
        self.parts = list(parts)

    def reset(self, batch: int) -> None:
        """Reset every part to its own slice size."""
        if batch != sum(n for _, n in self.parts):
            raise ValueError(f"batch {batch} != the slices' {sum(n for _, n in self.parts)}")
        for c, n in self.parts:
            c.reset(n)

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Each part's wrench (n, 4) for its slice, concatenated: (B, 4) float64."""
        out, i = [], 0
        for c, n in self.parts:
            out.append(c(t_s, x_est[i : i + n]).detach().to(torch.float64))
            i += n
        return torch.cat(out)


class _StackedEstimator:
    def __init__(self, parts: Sequence[tuple[Estimator, int]]) -> None:
        self.parts = list(parts)

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        i = 0
        for e, n in self.parts:
            e.update_block(
                np.ascontiguousarray(gyro[i : i + n]), np.ascontiguousarray(accel[i : i + n]), dt_s
            )
            i += n

    def state12(self) -> F64:
        return np.concatenate([e.state12() for e, _ in self.parts])


def stacked_estimator(parts: Sequence[tuple[EstimatorFactory | None, int]]) -> EstimatorFactory:
    """An estimator factory whose slices are built by each part's factory (None: strapdown)."""

    def make(R: F64, v: F64, p: F64) -> Estimator:
        built, i = [], 0
        for f, n in parts:
            sl = slice(i, i + n)
            args = (R[sl].copy(), v[sl].copy(), p[sl].copy())
            built.append((f(*args) if f is not None else FastStrapdown(*args), n))
            i += n
        return _StackedEstimator(built)

    return make


def _wind_of(f: FlightSpec, dryden_of: dict[str, DrydenSpec], dt_s: float) -> RotorPyWind:
    d = dryden_of.get(f.scenario.name)
    return scenario_wind(f) if d is None else dryden(d.sigma, np.zeros(3), d.altitude_m, dt_s)


@dataclass(frozen=True)
class RotorPyBatch:
    """One shard: every variant over one duration batch of cells × seeds on one airframe."""

    flyables: tuple[Flyable, ...]
    flights: tuple[FlightSpec, ...]
    airframe: Airframe
    sim: SimConfig
    imu: ImuSource
    dryden_of: dict[str, DrydenSpec]


def fly_rotorpy_batch(job: RotorPyBatch) -> SimResult:
    """Fly one :class:`RotorPyBatch` as one RotorPy batch (variants stacked)."""
    n, specs = len(job.flights), list(job.flights)
    ctrl = StackedController([(fl.make_controller(), n) for fl in job.flyables])
    est = stacked_estimator([(fl.estimator, n) for fl in job.flyables])
    dt = job.sim.physics_dt_s
    return fly_rotorpy(specs * len(job.flyables), ctrl, job.airframe, job.sim, imu=job.imu,
                       estimator=est, wind=lambda f: _wind_of(f, job.dryden_of, dt))  # fmt: skip


def fly_rotorpy_cells(
    fleets: Sequence[tuple[Airframe, Sequence[Flyable]]],
    cells: Sequence[Cell],
    seeds_per_cell: int,
    sim: SimConfig,
    stage_seed: int,
    imu: ImuSource,
    dryden_of: dict[str, DrydenSpec] | None = None,
    executor: Executor | None = None,
    on_done: DoneHook | None = None,
) -> pl.DataFrame:
    """Fly every variant × cell × seed of each (airframe, variants) in RotorPy.

    One shard per airframe and flight duration (airframes in order) runs on ``executor``
    (default: this process); ``on_done`` is called with a shard's index as it finishes.
    ``dryden_of`` maps a cell's scenario name to its turbulence (other cells: their gust).
    Returns one row per flight: airframe, variant, kind, level, seed, the DESIGN §5 metrics,
    the peak aerodynamic force RotorPy applied (N) and the flight's RMS wind speed (m/s).
    """
    dryden_of = dryden_of or {}
    dt = sim.physics_dt_s
    batches = list(duration_batches(cells, stage_seed, seeds_per_cell))
    jobs = [RotorPyBatch(tuple(fls), tuple(specs), af, sim, imu, dryden_of)
            for af, fls in fleets for _, specs in batches]  # fmt: skip
    results = (executor or LocalExecutor()).map(fly_rotorpy_batch, jobs, on_done)
    rows: list[dict[str, Any]] = []
    for af, flyables in fleets:
        for idx, specs in batches:
            res = next(results)
            n = len(specs)
            n_phys = round(specs[0].scenario.duration_s * sim.physics_rate_hz)
            wind_rms = [
                float(np.sqrt((sample_wind(_wind_of(f, dryden_of, dt),
                                           LegacyStream(stream_seed(f.seed, 3)), n_phys, dt) ** 2)
                              .sum(-1).mean()))
                for f in specs
            ]  # fmt: skip
            for v, fl in enumerate(flyables):
                for j, f in enumerate(specs):
                    b = v * n + j
                    c = cells[idx[j // seeds_per_cell]]
                    force = np.linalg.norm(res.disturbance[b, :, 0:3], axis=-1)
                    peak = float(np.nanmax(force)) if force.size else math.nan
                    rows.append(
                        {
                            "airframe": af.name,
                            "variant": fl.variant.value,
                            "kind": c.kind,
                            "level": float(c.level),
                            "seed": f.seed,
                            **flight_metrics(res, b).as_dict(),
                            "peak_aero_force_n": peak,
                            "wind_rms_m_s": wind_rms[j],
                        }
                    )
    return pl.DataFrame(rows)


__all__ = [
    "DrydenSpec",
    "RotorPyBatch",
    "StackedController",
    "fly_rotorpy_batch",
    "fly_rotorpy_cells",
    "on_airframe",
    "stacked_estimator",
    "transfer",
]
