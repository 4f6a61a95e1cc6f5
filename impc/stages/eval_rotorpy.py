"""Stage ``eval_rotorpy``: fly the variants in RotorPy, an independently written simulator.

Reads section ``eval_rotorpy`` (:class:`EvalRotorPyConfig`), ``paths`` and ``executor``;
writes ``<rotorpy_dir>/runs/``: ``flights.csv`` (every RotorPy flight) and ``metrics.json``,
built in a temporary folder and renamed. Stage ``report_rotorpy`` tabulates them beside
ours, so that neither our ``eval`` nor the RotorPy flights rerun when only the other side
changes: the comparison (seconds) is all that follows both.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import polars as pl

from impc.control.mpc import MPCConfig
from impc.errors import ConfigError, ImpcError
from impc.evaluation.grid import Cell
from impc.evaluation.variants import load, model_dir
from impc.io.atomic import atomic_dir
from impc.report.tables import aggregate
from impc.rotorpy.grid import DrydenSpec, fly_rotorpy_cells, on_airframe
from impc.rotorpy.vehicle import AIRFRAMES, airframe
from impc.scale.executor import open_executor
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario
from impc.sim.vehicle_file import load_vehicle
from impc.stages.sections import EvalRotorPyConfig, Paths, load_stage

SECTION = "eval_rotorpy"


def load_config(
    params: Path, overrides: list[str] | None = None
) -> tuple[EvalRotorPyConfig, Paths]:
    """Section ``eval_rotorpy`` (with overrides) and :class:`Paths`."""
    cfg, paths = load_stage(EvalRotorPyConfig, params, SECTION, overrides)
    known = (load_vehicle(paths.vehicle_file).name, *AIRFRAMES[1:])  # ours, then RotorPy's
    for name in cfg.airframes:
        if name not in known:
            raise ConfigError(
                f"eval_rotorpy.airframes: unknown {name!r} (known: {', '.join(known)})", params
            )
    if not cfg.airframes:
        raise ConfigError("eval_rotorpy.airframes: name at least one airframe", params)
    return cfg, paths


def plan_cells(
    cfg: EvalRotorPyConfig, scenarios_dir: Path
) -> tuple[list[Cell], dict[str, DrydenSpec]]:
    """The cells (initial, impulse, step, dryden; in our grid's order) and their turbulence."""
    cells: list[Cell] = []
    for kind, names in (
        ("initial", cfg.initial_cells),
        ("impulse", cfg.impulse_cells),
        ("step", cfg.step_cells),
    ):
        for name in names:
            sc = load_scenario(scenarios_dir / f"{name}.yaml")
            level = sc.initial_euler_deg[0] if kind == "initial" else sc.wind.speed_m_s
            cells.append(Cell(kind, float(level), sc))
    dryden_of: dict[str, DrydenSpec] = {}
    if cfg.dryden.sigmas:
        template = load_scenario(scenarios_dir / f"{cfg.dryden.template}.yaml")
        for sigma in cfg.dryden.sigmas:
            sc = template.model_copy(update={"name": f"dryden_{sigma:g}"})
            dryden_of[sc.name] = DrydenSpec(sigma, cfg.dryden.altitude_m)
            cells.append(Cell("dryden", float(sigma), sc))
    if not cells:
        raise ConfigError("eval_rotorpy: no cells to fly (all scenario lists are empty)")
    return cells, dryden_of


def check_models(cfg: EvalRotorPyConfig, paths: Paths) -> None:
    """Raise a one-line error unless every requested variant's model folder exists."""
    for v in cfg.variants:
        model_dir(paths.models_dir, v)


def run(
    cfg: EvalRotorPyConfig,
    paths: Paths,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """Fly every airframe's batch; write ``runs/``; return its metrics."""
    vehicle = load_vehicle(paths.vehicle_file)
    truth = vehicle.airframe
    guess = truth.scaled(cfg.mass_factor, cfg.inertia_factor)
    cells, dryden_of = plan_cells(cfg, paths.scenarios_dir)
    mpc = MPCConfig()
    flyables = [load(v, paths.models_dir, guess, mpc) for v in cfg.variants]
    sim = SimConfig(imu=vehicle.imu)
    n_batches = len({c.scenario.duration_s for c in cells})
    n_shards = len(cfg.airframes) * n_batches
    fleets = []
    for name in cfg.airframes:
        try:
            af = airframe(name, vehicle.name, truth)
        except ValueError as exc:
            raise ConfigError(str(exc), paths.vehicle_file) from None
        fleets.append((af, [f for f in (on_airframe(fl, af, truth, mpc) for fl in flyables) if f]))
    finished = 0

    def shard_done(i: int) -> None:
        nonlocal finished
        finished += 1
        if progress is not None:
            progress(cfg.airframes[i // n_batches], finished, n_shards)

    with open_executor(paths.executor) as ex:
        flights = fly_rotorpy_cells(fleets, cells, cfg.seeds_per_cell, sim, cfg.seed, cfg.imu,
                                    dryden_of, executor=ex, on_done=shard_done)  # fmt: skip
    if flights.is_empty():
        raise ImpcError("eval_rotorpy: the flight set is empty")
    metrics = _metrics(flights)
    with atomic_dir(paths.rotorpy_runs_dir) as out:
        flights.write_csv(out / "flights.csv")
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    return metrics


def _metrics(flights: pl.DataFrame) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for (af,), g in flights.group_by("airframe", maintain_order=True):
        for r in aggregate(g.drop("airframe")).to_dicts():
            key = f"{r['kind']}_{r['level']:g}"
            cell = out.setdefault(str(af), {}).setdefault(r["variant"], {}).setdefault(key, {})
            for k, v in r.items():
                if k not in ("variant", "kind", "level"):
                    cell[k] = None if v is None or v != v else v
    return out


__all__ = ["SECTION", "EvalRotorPyConfig", "check_models", "load_config", "plan_cells", "run"]
