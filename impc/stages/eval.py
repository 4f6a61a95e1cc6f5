"""Stage ``eval``: fly every variant through the paper's scenarios; tables, figures, report.

Reads section ``eval`` (:class:`EvalConfig`), ``paths`` and ``executor`` of ``params.yaml``
and the trained models; writes ``<reports_dir>/``: ``metrics.json`` (DVC metrics),
``flights.csv`` (every flight), ``table1_initial.{md,csv}``, ``table2_wind.{md,csv}``,
``breaking_speeds.{md,csv}``, PNG figures and ``report.md``. All of it is built in a
temporary folder and renamed when complete.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import polars as pl

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ConfigError, ImpcError
from impc.evaluation.belief import fly_belief_sweep, worse_cells
from impc.evaluation.grid import Cell, fly_cells, shard_count, table_cells
from impc.evaluation.sweep import breaking_speeds, sweep_cells
from impc.evaluation.variants import load, model_dir
from impc.io.atomic import atomic_dir
from impc.report import paper
from impc.report.belief import belief_table, belief_text, gap_table, gap_text
from impc.report.estimators import FILTERS, estimator_table, estimator_verdict, verdict_text
from impc.report.eval_figures import write_figures
from impc.report.tables import (
    aggregate,
    claims,
    table1,
    table2,
    table3,
    to_markdown,
    write_table,
)
from impc.scale.executor import open_executor
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario
from impc.sim.simulator import SimResult
from impc.sim.vehicle_file import load_vehicle
from impc.stages.sections import EvalConfig, Paths, load_stage

SECTION = "eval"


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[EvalConfig, Paths]:
    """Section ``eval`` (with overrides) and :class:`Paths` (the vehicle file checked)."""
    cfg, paths = load_stage(EvalConfig, params, SECTION, overrides)
    truth = load_vehicle(paths.vehicle_file).airframe
    for f in cfg.belief_factors:
        try:
            truth.scaled(f, f)
        except ValueError:
            raise ConfigError(
                f"eval.belief_factors: {f:g} x the vehicle's mass cannot hover: it needs "
                f"{f * truth.mass_kg * truth.gravity_m_s2:.2f} N, the four rotors give "
                f"{4 * truth.rotor_thrust_max_n:.2f} N",
                params,
            ) from None
    if cfg.sweep.speeds_m_s != sorted(cfg.sweep.speeds_m_s) or not cfg.sweep.speeds_m_s:
        raise ConfigError("eval.sweep.speeds_m_s must be a non-empty increasing list", params)
    return cfg, paths


def plan_cells(cfg: EvalConfig, scenarios_dir: Path) -> list[Cell]:
    """Every cell of the tables and the sweep, scenarios validated."""
    cells = table_cells(cfg.initial_cells, cfg.impulse_cells, cfg.step_cells, scenarios_dir)
    for kind, name in (("impulse", cfg.sweep.impulse), ("step", cfg.sweep.step)):
        cells += sweep_cells(
            kind, load_scenario(scenarios_dir / f"{name}.yaml"), cfg.sweep.speeds_m_s
        )
    if not cells:
        raise ConfigError("eval: no cells to fly (all scenario lists are empty)")
    return cells


def check_models(cfg: EvalConfig, paths: Paths) -> None:
    """Raise a one-line error unless every requested variant's model folder exists."""
    for v in cfg.variants:
        model_dir(paths.models_dir, v)


def run(
    cfg: EvalConfig, paths: Paths, progress: Callable[[str, int, int], None] | None = None
) -> dict[str, Any]:
    """Fly, score and report; return the metrics written to ``metrics.json``."""
    vehicle = load_vehicle(paths.vehicle_file)
    truth = vehicle.airframe
    guess = truth.scaled(cfg.mass_factor, cfg.inertia_factor)
    cells = plan_cells(cfg, paths.scenarios_dir)
    flyables = [load(v, paths.models_dir, guess, MPCConfig(), cfg.ahrs) for v in cfg.variants]
    sim = SimConfig(imu=vehicle.imu)
    per_variant = shard_count(cells, cfg.seeds_per_cell, cfg.batch_size)
    finished = 0

    def shard_done(i: int) -> None:
        nonlocal finished
        finished += 1
        if progress is not None:
            progress(cfg.variants[i // per_variant].value, finished, per_variant * len(flyables))

    with open_executor(paths.executor) as ex:
        flown = fly_cells(flyables, cells, cfg.seeds_per_cell, truth, sim, cfg.seed,
                          keep=lambda c: c.kind != "initial" or c.level == 20.0,
                          shard_flights=cfg.batch_size, executor=ex,
                          on_done=shard_done)  # fmt: skip
    frames = [df for df, _ in flown]
    kept: dict[str, dict[tuple[str, float], SimResult]] = {
        fl.variant.value: keep for fl, (_, keep) in zip(flyables, flown, strict=True)
    }
    flights = pl.concat(frames)
    if flights.is_empty():
        raise ImpcError("eval: the flight set is empty")
    agg = aggregate(flights)
    names = [v.value for v in cfg.variants]
    t1 = table1(agg, [v for v in names if v != "ppo"])
    speeds = sorted({int(c.level) for c in cells if c.kind in ("impulse", "step")})
    t2 = table2(agg, names, speeds)
    br = breaking_speeds(flights)
    t3 = table3(_learned_reports(paths.models_dir, names))
    check = claims(agg) if {"impc", "imu_mpc"} <= set(names) else pl.DataFrame()
    estimators = estimator_table(agg, names) if "imu_mpc" in names else pl.DataFrame()
    worse = worse_cells(check, cells) if not check.is_empty() else []
    gaps = gap_table(agg, [(c.kind, c.level) for c in worse])
    sweep = _fly_beliefs(cfg, paths, worse, truth, sim, progress)
    beliefs, beliefs_md = belief_table(sweep), belief_text(sweep)
    verdict = estimator_verdict(agg, names)
    metrics = _metrics(agg, br)
    if verdict:
        metrics["attitude_estimation_learned_vs_classic_and_filters"] = verdict
    if not check.is_empty():
        worse = [r["cell"] for r in check.to_dicts() if "NO" in r.values()]
        metrics["claim_impc_no_worse_than_imu_mpc"] = {"cells": check.height, "worse_in": worse}
    with atomic_dir(paths.reports_dir) as out:
        flights.write_csv(out / "flights.csv")
        write_table(t1, out / "table1_initial")
        write_table(t2, out / "table2_wind")
        write_table(br, out / "breaking_speeds")
        if not t3.is_empty():
            write_table(t3, out / "table3_learned")
        if not check.is_empty():
            write_table(check, out / "claim_impc_vs_imu_mpc")
        if not estimators.is_empty():
            write_table(estimators, out / "estimators")
        if not gaps.is_empty():
            write_table(gaps, out / "control_gap")
        if not beliefs.is_empty():
            write_table(beliefs, out / "belief_sweep")
        figures = write_figures(kept, paths.models_dir, out)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
        est_text = _estimator_text(estimators, verdict, names)
        gap_md = _gap_text(gaps, beliefs, check, cfg) + beliefs_md
        text = _report(t1, t2, br, check, figures, cfg, est_text, gap_md) + (
            "\n## Table 3: learned mass and inertia (all training flights)\n\n"
            "Per initial attitude (the paper's layout): `python benchmarks/train_table3.py`.\n\n"
            + to_markdown(t3)
            if not t3.is_empty()
            else ""
        )
        (out / "report.md").write_text(text, encoding="utf-8")
    return metrics


def _learned_reports(models_dir: Path, variants: list[str]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for v, model in (("imu_mpc_plus", "mpc_plus"), ("impc", "impc")):
        path = models_dir / model / "learned_params.json"
        if v in variants and path.is_file():
            out[model] = json.loads(path.read_text(encoding="utf-8"))
    return out


def _metrics(agg: pl.DataFrame, br: pl.DataFrame) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for r in agg.to_dicts():
        cell = out.setdefault(r["variant"], {}).setdefault(f"{r['kind']}_{r['level']:g}", {})
        for k, v in r.items():
            if k not in ("variant", "kind", "level"):
                cell[k] = None if v is None or v != v else v
    for r in br.to_dicts():
        out.setdefault(r["variant"], {})[f"breaking_speed_{r['kind']}_m_s"] = (
            None if r["breaking_speed_m_s"] != r["breaking_speed_m_s"] else r["breaking_speed_m_s"]
        )
    return out


def _claim_text(check: pl.DataFrame) -> str:
    if check.is_empty():
        return "Not checked: iMPC and IMU+MPC were not both evaluated.\n"
    worse = [r["cell"] for r in check.to_dicts() if "NO" in r.values()]
    head = (
        f"iMPC is no worse than IMU+MPC on SSE and ST in all {check.height} cells.\n"
        if not worse
        else f"iMPC is **worse** than IMU+MPC on SSE or ST in {len(worse)} of {check.height} "
        f"cells: {', '.join(worse)}. The paper claims it is better in all of them.\n"
    )
    return head + "\n" + to_markdown(check)


def _fly_beliefs(
    cfg: EvalConfig,
    paths: Paths,
    cells: list[Cell],
    truth: VehicleParams,
    sim: SimConfig,
    progress: Callable[[str, int, int], None] | None,
) -> pl.DataFrame:
    """IMU+MPC at each believed factor in ``cells`` (the flights of ``impc.evaluation.belief``)."""
    if not cells or not cfg.belief_factors:
        return pl.DataFrame()
    done = 0
    total = shard_count(cells, cfg.seeds_per_cell, cfg.batch_size) * len(cfg.belief_factors)

    def shard_done(_: int) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress("belief sweep", done, total)

    with open_executor(paths.executor) as ex:
        return fly_belief_sweep(cells, cfg.belief_factors, truth, sim, cfg.seeds_per_cell,
                                cfg.seed, paths.models_dir, shard_flights=cfg.batch_size,
                                executor=ex, on_done=shard_done)  # fmt: skip


def _gap_text(
    gaps: pl.DataFrame, beliefs: pl.DataFrame, check: pl.DataFrame, cfg: EvalConfig
) -> str:
    if check.is_empty():
        return "Not measured: iMPC and IMU+MPC were not both evaluated.\n"
    text = gap_text(gaps)
    if gaps.is_empty():
        return text
    if beliefs.is_empty():
        return text + "\n" + to_markdown(gaps) + "\nNo belief sweep flown (eval.belief_factors).\n"
    return (
        text + "\n" + to_markdown(gaps) + "\nIMU+MPC in the same cells, same seeds, believing "
        "the mass and inertia at each factor of the truth (the eval's initial guess is "
        f"{cfg.mass_factor:g} × mass, {cfg.inertia_factor:g} × inertia; iMPC's learned model is "
        "close to 1 ×, Table 3):\n\n" + to_markdown(beliefs)
    )


def _estimator_text(table: pl.DataFrame, verdict: dict[str, dict[str, object]],
                    names: list[str]) -> str:  # fmt: skip
    if table.is_empty():
        return "Not compared: IMU+MPC (the classic IMU) was not evaluated.\n"
    flown = any(f in names for f in FILTERS)
    head = (
        "Onboard attitude-estimation error per cell (1e-3 rad, mean ± std over the seeds "
        "that kept control; each filter row flies the nominal MPC, docs/ESTIMATORS.md).\n\n"
    )
    return head + verdict_text(verdict, flown) + "\n" + to_markdown(table)


def _report(
    t1: pl.DataFrame,
    t2: pl.DataFrame,
    br: pl.DataFrame,
    check: pl.DataFrame,
    figures: list[tuple[str, str]],
    cfg: EvalConfig,
    estimators: str,
    gap: str,
) -> str:
    parts = [
        "# Evaluation report\n",
        f"Closed loop on the simulator, {cfg.seeds_per_cell} seeds per cell (mean ± std over "
        "the flights that kept control; lost flights are counted). Paper columns: He, Qiu, "
        "Geng (L4DC 2025), Tables 1–2, customised simulation.\n",
        "## Table 1: initial attitude on all three axes\n", to_markdown(t1),
        "## Table 2: impulse and step wind gusts\n", to_markdown(t2),
        "## The paper's claim: iMPC no worse than IMU+MPC (SSE and ST, every cell)\n",
        _claim_text(check),
        "## Where iMPC is worse: the gap's parts and the believed model's gain\n",
        gap,
        "## Attitude estimation: the classic IMU, the learned IMU and the AHRS filters\n",
        estimators,
        "## Wind sweep: speed at which each variant loses control\n",
        f"Paper: iMPC impulse {paper.BREAKING_SPEED_M_S['impulse']['impc']:g} m/s, step "
        f"{paper.BREAKING_SPEED_M_S['step']['impc']:g} m/s; PPO 15 m/s.\n", to_markdown(br),
        "## Cross-simulator validation (RotorPy)\n",
        "The same variants flown in RotorPy, an independently written simulator, with its rows "
        "beside these: `report/report.md` under `paths.rotorpy_dir` (stages `eval_rotorpy`, "
        "`report_rotorpy`; `docs/ROTORPY.md`).\n",
        "## Runtime per 50 Hz control step\n",
        "Wall-clock figures stay out of this report (same params, same bytes): "
        "`python benchmarks/eval_runtime_bench.py` measures each variant's controller and "
        "estimator time per step and the rate it sustains; results in "
        "`benchmarks/RESULTS.md`.\n",
        "## Figures\n",
    ]  # fmt: skip
    parts += [f"### {title}\n\n![{title}]({name})\n" for title, name in figures]
    return "\n".join(parts)


__all__ = ["SECTION", "EvalConfig", "check_models", "load_config", "plan_cells", "run"]
