"""The control gap measured: IMU+MPC flown with a swept belief of mass and inertia (issue 19).

Where iMPC settles slower or holds a larger steady-state error than IMU+MPC, two things
differ between the rows: the estimator (learned vs classic IMU) and the model the MPC
believes (learned, ≈ the truth, vs the initial guess, 1.5 × the truth). The paper's 2 × 2
rows already separate them (IMU+MPC⁺ changes only the model, IMU⁺+MPC only the estimator);
this sweep shows *how* the model acts: the same IMU+MPC, the same seeds, flown believing
``factor × truth`` for mass and inertia together. A larger believed mass and inertia make
the MPC command a larger wrench for the same attitude error, i.e. a higher gain, so the
guess (1.5 ×) can settle faster than the truth (1.0 ×) in a gust.

The flights keep the main grid's seeds (each cell flown at its own index), so the row at
the eval's own ``mass_factor`` repeats IMU+MPC's flights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import polars as pl

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.grid import Cell, fly_cells
from impc.evaluation.names import Variant
from impc.evaluation.variants import load
from impc.scale.executor import DoneHook, Executor
from impc.sim.config import SimConfig


def cell_name(kind: str, level: float) -> str:
    """The name a cell has in the claim table (``"impulse 15"``)."""
    return f"{kind} {level:g}"


def worse_cells(check: pl.DataFrame, cells: Sequence[Cell]) -> list[Cell]:
    """The cells of ``cells`` whose claim row says iMPC is worse (a ``NO``), each keeping its
    index in the grid as its seed index."""
    worse = {r["cell"] for r in check.to_dicts() if "NO" in r.values()}
    return [
        replace(c, seed_index=i) for i, c in enumerate(cells) if cell_name(c.kind, c.level) in worse
    ]


def fly_belief_sweep(
    cells: Sequence[Cell],
    factors: Sequence[float],
    truth: VehicleParams,
    sim: SimConfig,
    seeds_per_cell: int,
    stage_seed: int,
    models_dir: Path,
    *,
    shard_flights: int | None = None,
    executor: Executor | None = None,
    on_done: DoneHook | None = None,
) -> pl.DataFrame:
    """Fly IMU+MPC through ``cells`` believing ``factor × truth`` (mass and inertia) for
    each factor; one row per flight with a ``belief_factor`` column."""
    frames = []
    for f in factors:
        flyable = load(Variant.IMU_MPC, models_dir, truth.scaled(f, f), MPCConfig())
        ((df, _),) = fly_cells([flyable], cells, seeds_per_cell, truth, sim, stage_seed,
                               shard_flights=shard_flights, executor=executor,
                               on_done=on_done)  # fmt: skip
        frames.append(df.with_columns(pl.lit(float(f)).alias("belief_factor")))
    return pl.concat(frames) if frames else pl.DataFrame()


__all__ = ["cell_name", "fly_belief_sweep", "worse_cells"]
