"""The scenario grid flown in RotorPy: every variant of a cell in one batched plant.

All variants × cells × seeds of one airframe fly as one RotorPy batch (RotorPy's batched
dynamics cost little more for 500 vehicles than for 50); each variant's controller and
estimator see only their own slice of it (:mod:`impc.evaluation.stacked`), and the one
cell runner (:func:`~impc.evaluation.grid.fly_grid`) flies it as :class:`RotorPyGrid`.
Flight seeds are those of our grid (:func:`eval_seed` of the cell's index), so a cell's
flights in RotorPy and in ours share their IMU unit and turn-on biases.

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
import polars as pl

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.grid import Cell, fly_grid
from impc.evaluation.variants import Flyable
from impc.rotorpy.plant import rotorpy_plant, scenario_wind
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.rotorpy.vehicle import Airframe
from impc.rotorpy.wind import RotorPyWind, dryden, sample_wind
from impc.scale.executor import DoneHook, Executor
from impc.sim.config import FlightSpec, ImuSource, SimConfig
from impc.sim.plant import PlantFactory, SimResult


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
    return Flyable(fl.variant, lambda: MPCController(believed, mpc), fl.estimator, believed,
                   fl.fallback_rate)  # fmt: skip


def _wind_of(f: FlightSpec, dryden_of: dict[str, DrydenSpec], dt_s: float) -> RotorPyWind:
    d = dryden_of.get(f.scenario.name)
    return scenario_wind(f) if d is None else dryden(d.sigma, np.zeros(3), d.altitude_m, dt_s)


@dataclass(frozen=True)
class RotorPyGrid:
    """The grid in RotorPy on airframe ``airframe``: every variant of a shard in one batch;
    rows lead with the airframe and end with the peak aerodynamic force RotorPy applied (N)
    and the flight's RMS wind speed (m/s)."""

    airframe: Airframe
    imu: ImuSource
    dryden_of: dict[str, DrydenSpec]
    stacked: bool = True

    @property
    def label(self) -> dict[str, Any]:
        """The airframe column."""
        return {"airframe": self.airframe.name}

    def factory(self, sim: SimConfig) -> PlantFactory:
        """:func:`~impc.rotorpy.plant.rotorpy_plant` in each flight's wind (gust or Dryden)."""
        dt = sim.physics_dt_s
        return rotorpy_plant(self.airframe, sim, self.imu,
                             lambda f: _wind_of(f, self.dryden_of, dt))  # fmt: skip

    def extra_columns(
        self, res: SimResult, specs: Sequence[FlightSpec], sim: SimConfig
    ) -> list[dict[str, Any]]:
        """Each flight's peak aerodynamic force, and the RMS of its wind (the same draws)."""
        dt = sim.physics_dt_s
        n_phys = round(specs[0].scenario.duration_s * sim.physics_rate_hz)
        wind_rms = [
            float(np.sqrt((sample_wind(_wind_of(f, self.dryden_of, dt),
                                       LegacyStream(stream_seed(f.seed, 3)), n_phys, dt) ** 2)
                          .sum(-1).mean()))
            for f in specs
        ]  # fmt: skip
        out: list[dict[str, Any]] = []
        for b in range(len(res.lost)):
            force = np.linalg.norm(res.disturbance[b, :, 0:3], axis=-1)
            peak = float(np.nanmax(force)) if force.size else math.nan
            out.append({"peak_aero_force_n": peak, "wind_rms_m_s": wind_rms[b % len(specs)]})
        return out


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
    """:func:`~impc.evaluation.grid.fly_grid` in RotorPy, each (airframe, variants) its plant.

    One shard per airframe and flight duration (airframes in order) runs on ``executor``
    (default: this process); ``on_done`` is called with a shard's index as it finishes.
    ``dryden_of`` maps a cell's scenario name to its turbulence (other cells: their gust).
    Returns one row per flight: airframe, variant, kind, level, seed, the DESIGN §5 metrics,
    the peak aerodynamic force RotorPy applied (N) and the flight's RMS wind speed (m/s);
    airframe by airframe, duration batch by batch, variant by variant.
    """
    grids = [(RotorPyGrid(af, imu, dryden_of or {}), fls) for af, fls in fleets]
    flown = fly_grid(grids, sim, cells, seeds_per_cell, stage_seed, executor=executor,
                     on_done=on_done)  # fmt: skip
    return pl.DataFrame([r for per, _ in flown for batch in zip(*per, strict=True)
                         for rows in batch for r in rows])  # fmt: skip


__all__ = [
    "DrydenSpec",
    "RotorPyGrid",
    "fly_rotorpy_cells",
    "on_airframe",
    "transfer",
]
