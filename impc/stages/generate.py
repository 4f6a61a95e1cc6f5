"""Stage ``generate``: fly the scenarios with IMU+MPC (initial-guess parameters) and log them.

Reads section ``generate`` (:class:`GenerateConfig`), ``paths`` and ``executor`` (where the
shards fly: docs/SCALE.md) of ``params.yaml``;
writes ``<sim_dir>/{train,test}/<flight>/`` (rosbag2 + MCAP) and ``<sim_dir>/flights.parquet``
(id, split, scenario, seed, duration, lost-control flag). The whole ``sim_dir`` is built
under a temporary name and renamed when complete, so an interrupted run leaves the previous
output intact. Same params → byte-identical files.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

import impc
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ConfigError
from impc.io.atomic import atomic_dir
from impc.io.writer import write_flight
from impc.metrics.attitude import AttitudeMetrics
from impc.metrics.flight import flight_metrics
from impc.scale.executor import open_executor
from impc.scale.jobs import EncodeBatch, MPCBatch, fly_encode_batch, fly_mpc_batch
from impc.scale.shards import shard_indices
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import Scenario, load_scenarios
from impc.sim.vehicle_file import load_vehicle
from impc.stages.sections import GenerateConfig, Paths, SplitConfig, load_stage

SECTION = "generate"

SPLITS = ("train", "test")
INDEX_FILE = "flights.parquet"


@dataclass(frozen=True)
class PlannedFlight:
    """One flight to fly and where it goes."""

    flight_id: str
    split: str
    scenario: Scenario
    seed: int


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[GenerateConfig, Paths]:
    """Section ``generate`` (with overrides) and :class:`Paths` of ``params``; the vehicle
    file is checked here, before anything flies."""
    cfg, paths = load_stage(GenerateConfig, params, SECTION, overrides)
    load_vehicle(paths.vehicle_file)
    return cfg, paths


def flight_seed(stage_seed: int, split: str, index: int) -> int:
    """Seed of flight ``index`` of ``split`` (splits draw from disjoint seed streams)."""
    ss = np.random.SeedSequence([stage_seed, SPLITS.index(split), index])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def plan(cfg: GenerateConfig, scenarios_dir: Path) -> list[PlannedFlight]:
    """Every flight of both splits, in a fixed order; seeds are checked to be disjoint."""
    flights: list[PlannedFlight] = []
    for split in SPLITS:
        sc_cfg: SplitConfig = getattr(cfg, split)
        index = 0
        for sc in load_scenarios(scenarios_dir, sc_cfg.scenarios):
            for j in range(sc_cfg.count(sc.name)):
                fid = f"{split}_{sc.name}_{j:03d}"
                flights.append(PlannedFlight(fid, split, sc, flight_seed(cfg.seed, split, index)))
                index += 1
    seeds = [f.seed for f in flights]
    if len(set(seeds)) != len(seeds):
        raise ConfigError("generate.seed gives two flights the same seed; pick another seed")
    return flights


def shards(flights: list[PlannedFlight], size: int) -> list[list[PlannedFlight]]:
    """The plan cut into shards of at most ``size`` flights of one duration (plan order)."""
    return [[flights[i] for i in idx]
            for idx in shard_indices([f.scenario.duration_s for f in flights], size)]  # fmt: skip


def _vehicle_dict(v: VehicleParams) -> dict[str, Any]:
    d = v.model_dump()
    d["inertia_kgm2"] = [list(r) for r in v.inertia_kgm2]
    return d


def run(
    cfg: GenerateConfig,
    paths: Paths,
    progress: Callable[[int, int], None] | None = None,
    flights: list[PlannedFlight] | None = None,
) -> pl.DataFrame:
    """Fly every planned flight, write the logs and the index; return the index.

    Args:
        cfg: the stage config.
        paths: scenario folder and output folder.
        progress: called with (control steps done, total control steps) after each shard.
        flights: the plan, if already made by :func:`plan` (it validates the scenarios).
    """
    flights = plan(cfg, paths.scenarios_dir) if flights is None else flights
    vehicle = load_vehicle(paths.vehicle_file)
    truth = vehicle.airframe
    believed = truth.scaled(cfg.controller.mass_factor, cfg.controller.inertia_factor)
    mpc_cfg = MPCConfig(horizon=cfg.controller.horizon, dt_s=cfg.controller.dt_s)
    if not math.isclose(cfg.controller.dt_s, 0.02):
        raise ConfigError("generate.controller.dt_s must equal the 50 Hz control period 0.02 s")
    sim_cfg = SimConfig(**cfg.noise.model_dump(), imu=vehicle.imu)
    common = {
        "source": {"kind": "sim", "simulator": "impc.sim"},
        "software_version": impc.__version__,
        "vehicle": _vehicle_dict(truth),
        "controller": {
            "kind": "imu+mpc",
            "believed_vehicle": _vehicle_dict(believed),
            "mass_factor": cfg.controller.mass_factor,
            "inertia_factor": cfg.controller.inertia_factor,
            "horizon": mpc_cfg.horizon,
            "dt_s": mpc_cfg.dt_s,
            "limits": mpc_cfg.limits,
            "weights": mpc_cfg.weights.model_dump(),
        },
        "noise": {
            **cfg.noise.model_dump(),
            "imu": sim_cfg.imu.model_dump(),
            "aero": sim_cfg.aero.model_dump(),
        },
        "has_ground_truth": True,
    }
    total = sum(round(f.scenario.duration_s * sim_cfg.control_rate_hz) for f in flights)
    batches = shards(flights, cfg.batch_size)
    jobs = [MPCBatch(tuple(FlightSpec(f.scenario, f.seed) for f in b), believed, mpc_cfg, truth,
                     sim_cfg) for b in batches]  # fmt: skip
    steps = [round(b[0].scenario.duration_s * sim_cfg.control_rate_hz) * len(b) for b in batches]
    done = 0

    def shard_done(i: int) -> None:
        nonlocal done
        done += steps[i]
        if progress is not None:
            progress(done, total)

    def meta(f: PlannedFlight) -> dict[str, Any]:
        return {**common, "flight_id": f.flight_id, "split": f.split, "seed": f.seed,
                "scenario": f.scenario.model_dump(mode="json")}  # fmt: skip

    rows: list[dict[str, Any]] = []
    with atomic_dir(paths.sim_dir) as out, open_executor(paths.executor) as ex:
        if paths.executor.kind == "local":  # fly, score and write here, shard by shard
            for batch, sim in zip(batches, ex.map(fly_mpc_batch, jobs, shard_done), strict=True):
                for i, f in enumerate(batch):
                    m = flight_metrics(sim, i)
                    write_flight(out / f.split / f.flight_id, flight_log(sim, i, meta(f)))
                    rows.append(_row(f, bool(sim.lost[i]), m))
        else:  # the workers also score and encode: the driver only stores the bytes
            enc = [
                EncodeBatch(j, tuple(meta(f) for f in b))
                for j, b in zip(jobs, batches, strict=True)
            ]
            for batch, flown in zip(
                batches, ex.map(fly_encode_batch, enc, shard_done), strict=True
            ):
                for f, e in zip(batch, flown, strict=True):
                    d = out / f.split / f.flight_id
                    d.mkdir(parents=True)
                    for name, data in e.files.items():
                        (d / name).write_bytes(data)
                    rows.append(_row(f, e.lost, e.metrics))
        index = pl.DataFrame(rows).sort("id")
        index.write_parquet(out / INDEX_FILE, statistics=False)
    return index


def _row(f: PlannedFlight, lost: bool, m: AttitudeMetrics) -> dict[str, Any]:
    return {
        "id": f.flight_id, "split": f.split, "scenario": f.scenario.name, "seed": f.seed,
        "duration_s": f.scenario.duration_s, "lost_control": lost,
        "settling_time_s": m.settling_time_s, "sse_deg": m.sse_deg,
        "imu_rmse_rad": m.imu_rmse_rad,
    }  # fmt: skip


def summarise(index: pl.DataFrame) -> pl.DataFrame:
    """Per split and scenario: flights, lost, mean settling time, SSE and IMU RMSE."""
    return (
        index.group_by("split", "scenario", maintain_order=True)
        .agg(
            pl.len().alias("flights"),
            pl.col("lost_control").sum().alias("lost"),
            pl.col("settling_time_s").mean().alias("ST (s)"),
            pl.col("sse_deg").mean().alias("SSE (deg)"),
            (1e3 * pl.col("imu_rmse_rad")).mean().alias("IMU (1e-3 rad)"),
        )
        .sort("split", "scenario", descending=[True, False])
    )


__all__ = [
    "SECTION",
    "GenerateConfig",
    "PlannedFlight",
    "flight_seed",
    "load_config",
    "plan",
    "run",
    "shards",
]
