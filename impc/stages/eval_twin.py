"""Stage ``eval_twin``: the controllers flown on a twin identified from a log (issue 15).

``impc-pipeline eval-twin --twin datasets/models/twin/NAME`` flies, on the twin of
``train_twin`` (its airframe, motor lag, control delay and IMU grade are the plant), the
paper's cells of Tables 1-2, ``seeds_per_cell`` flights each:

* **IMU+MPC (nominal)**: the MPC believes the vehicle a user would fly without
  identification (``nominal_file``, the Iris by default);
* **IMU+MPC⁺ (twin)**: the MPC believes the identified twin;

and, beside them, **the log's own controller**: PX4's attitude tracking in the log's in-air
part (:mod:`impc.reallog.px4_tracking`), where the source is a ULog with its setpoints.
iMPC (the twin's parameters and its denoiser) is IMU+MPC⁺ (twin) flight for flight where
the twin's never-worse gate kept the classic IMU (``twin.json``, ``denoiser``), and the report
says so with the gate's reason; where a gate ever takes a denoiser, it is not flown: the
denoiser of ``train_real`` learned the log's own sensor, while the twin's IMU is a noise
model of the grade in its vehicle file. Writes ``<twin_dir>/NAME/`` atomically: flights.csv,
twin_table.{md,csv}, metrics.json, report.md and its figures (:mod:`impc.report.twin_figures`:
RMSE and ST per cell with the log's own as a reference; both rows' flights from 20°).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import polars as pl

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError, LogError
from impc.evaluation.grid import fly_cells, shard_count, table_cells
from impc.evaluation.names import Variant
from impc.evaluation.variants import Flyable
from impc.io.atomic import atomic_dir
from impc.io.reader import read_metadata
from impc.reallog.px4_tracking import attitude_tracking
from impc.report.tables import aggregate, plus_minus, to_markdown, write_table
from impc.report.twin_figures import ATTITUDE_CELL, twin_figures
from impc.scale.executor import open_executor
from impc.sim.config import SimConfig
from impc.sim.plant import Controller
from impc.sim.vehicle_file import VehicleFile, load_vehicle
from impc.stages.sections import EvalTwinConfig, Paths, load_stage

SECTION = "eval_twin"
_ROWS = {Variant.IMU_MPC: "IMU+MPC (nominal)", Variant.IMU_MPC_PLUS: "IMU+MPC⁺ (twin)"}
_METRICS = (("settling_time_s", "ST (s)"), ("rmse_deg", "RMSE (°)"), ("sse_deg", "SSE (°)"),
            ("imu_rmse_rad", "IMU (1e-3 rad)"))  # fmt: skip


def load_config(
    params: Path, twin: Path, overrides: list[str] | None = None
) -> tuple[EvalTwinConfig, Paths, VehicleFile, VehicleFile]:
    """Section ``eval_twin``, :class:`Paths`, the twin's and the nominal vehicle files.

    Raises:
        ImpcError: ``twin`` holds no ``vehicle.yaml`` (one line, naming the folder).
    """
    cfg, paths = load_stage(EvalTwinConfig, params, SECTION, overrides)
    if not (Path(twin) / "vehicle.yaml").is_file():
        raise ImpcError(f"{twin}: no vehicle.yaml (run `impc-pipeline train --variant twin`)")
    return cfg, paths, load_vehicle(Path(twin) / "vehicle.yaml"), load_vehicle(cfg.nominal_file)


def _log_tracking(flight_dir: Path, root: Path) -> dict[str, Any]:
    """PX4's own attitude tracking in the twin's source log, or why there is none."""
    try:
        source = read_metadata(flight_dir).raw.get("source") or {}
    except LogError as exc:
        return {"not_measured": f"no ingested flight to find the source log in ({exc})"}
    file = root / str(source.get("file", ""))
    if source.get("kind") != "ulog" or not file.is_file():
        return {"not_measured": "the source is not a PX4 ULog in this checkout"}
    try:
        return attitude_tracking(file).to_json()
    except LogError as exc:
        return {"not_measured": str(exc)}


def _controller(believed: VehicleParams) -> Callable[[], Controller]:
    """A factory of IMU+MPC believing ``believed``."""
    return lambda: MPCController(believed, MPCConfig())


def _table(agg: pl.DataFrame) -> pl.DataFrame:
    rows = []
    for r in agg.to_dicts():
        row: dict[str, object] = {
            "cell": f"{r['kind']} {r['level']:g}",
            "controller": _ROWS[Variant(r["variant"])],
            "lost": f"{r['lost']}/{r['flights']}",
        }
        for col, label in _METRICS:
            row[label] = plus_minus(r[f"{col}_mean"], r[f"{col}_std"])
        rows.append(row)
    return pl.DataFrame(rows)


def run(
    cfg: EvalTwinConfig,
    paths: Paths,
    twin_dir: Path,
    twin: VehicleFile,
    nominal: VehicleFile,
    progress: Callable[[str, int, int], None] | None = None,
    root: Path = Path(),
) -> dict[str, Any]:
    """Fly both rows on the twin, measure the log's tracking, write the report."""
    name = Path(twin_dir).resolve().name
    cells = table_cells(cfg.initial_cells, cfg.impulse_cells, cfg.step_cells, paths.scenarios_dir)
    believed = {Variant.IMU_MPC: nominal.airframe, Variant.IMU_MPC_PLUS: twin.airframe}
    flyables = [Flyable(v, _controller(b), None, b) for v, b in believed.items()]
    total = len(flyables) * shard_count(cells, cfg.seeds_per_cell, cfg.batch_size)
    done = 0

    def shard_done(_: int) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(f"eval twin {name}", done, total)

    with open_executor(paths.executor) as ex:
        flown = fly_cells(flyables, cells, cfg.seeds_per_cell, twin.airframe,
                          SimConfig(imu=twin.imu), cfg.seed, shard_flights=cfg.batch_size,
                          executor=ex, on_done=shard_done,
                          keep=lambda c: (c.kind, c.level) == ATTITUDE_CELL)  # fmt: skip
    flights = pl.concat([df for df, _ in flown])
    agg = aggregate(flights)
    table = _table(agg)
    tracking = _log_tracking(paths.real_dir / name, root)
    gate = _denoiser_gate(Path(twin_dir))
    metrics = {"twin": name, "rows": table.to_dicts(), "log_attitude_tracking": tracking,
               "denoiser_gate": gate}  # fmt: skip
    out_dir = paths.twin_dir / name
    with atomic_dir(out_dir) as out:
        flights.write_csv(out / "flights.csv")
        write_table(table, out / "twin_table")
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
        kept = {fl.variant.value: k for fl, (_, k) in zip(flyables, flown, strict=True)}
        figures = twin_figures(agg, kept, {v.value: label for v, label in _ROWS.items()},
                               tracking, out)  # fmt: skip
        report = _report(name, twin, nominal, table, tracking, cfg, gate) + _figures_md(figures)
        (out / "report.md").write_text(report)
    return metrics


def _figures_md(figures: list[tuple[str, str]]) -> str:
    """The report's figure links."""
    return "\n## Figures\n\n" + "".join(f"![{c}]({f})\n\n" for c, f in figures)


def _steps_md(tracking: dict[str, Any]) -> str:
    """The log's settling after its setpoint steps, beside its RMSE."""
    if not tracking["steps_found"]:
        return f"Settling after setpoint steps: not measured, {tracking['steps_note']}.\n"
    listed = ", ".join(
        f"{s['t_s']:.1f} s ({s['size_deg']:.1f}°: "
        + ("not settled" if s["settling_s"] is None else f"{s['settling_s']:.3f} s")
        + ")"
        for s in tracking["steps"]
    )
    settled = (f"median {tracking['settling_median_s']:.3f} s, max "
               f"{tracking['settling_max_s']:.3f} s" if tracking["steps_settled"]
               else "none settled")  # fmt: skip
    return (
        f"Settling after setpoint steps (the ST of the rows above, ±1.5° of the steady error "
        f"to the post-step setpoint): {tracking['steps_found']} step(s), "
        f"{tracking['steps_settled']} settled, {settled}; at {listed}.\n"
    )


def _denoiser_gate(twin_dir: Path) -> dict[str, Any]:
    """The twin's denoiser choice (``twin.json``: ``denoiser``, ``why``), or not judged."""
    try:
        gate = json.loads((twin_dir / "twin.json").read_text(encoding="utf-8"))["denoiser"]
        return {"denoiser": str(gate["denoiser"]), "why": str(gate.get("why", ""))}
    except (OSError, ValueError, KeyError, TypeError):
        return {"denoiser": "classic", "why": "the twin records no denoiser gate (twin.json)"}


def _report(
    name: str,
    twin: VehicleFile,
    nominal: VehicleFile,
    table: pl.DataFrame,
    tracking: dict[str, Any],
    cfg: EvalTwinConfig,
    gate: dict[str, Any],
) -> str:
    tw, nom = twin.airframe, nominal.airframe
    lines = [
        f"# Controllers on the twin of {name}\n",
        f"Plant: the twin `{twin.name}` (mass {tw.mass_kg:g} kg, inertia diagonal "
        f"{', '.join(f'{tw.inertia_kgm2[i][i]:.4g}' for i in range(3))} kg·m², motor lag "
        f"{tw.motor_time_constant_s * 1e3:.1f} ms, control delay {tw.control_delay_s * 1e3:.1f} "
        f"ms; its identification, intervals and what was not identified: the twin's "
        f"twin.json). IMU+MPC (nominal) believes `{nominal.name}` (mass {nom.mass_kg:g} kg); "
        f"IMU+MPC⁺ (twin) believes the twin. {cfg.seeds_per_cell} seeds per cell (mean ± "
        "std over the flights that kept control).\n",
        to_markdown(table),
        "✗: no flight of the cell gave a value (for ST: none settled within the flight; lost "
        "flights are counted in `lost`).\n",
        "## The log's own controller\n",
    ]
    if "not_measured" in tracking:
        lines.append(f"Not measured: {tracking['not_measured']}.\n")
    else:
        lines.append(
            f"PX4's attitude tracking in the air ({tracking['in_air_s']:.1f} s, "
            f"{tracking['samples']} samples, setpoint logged at "
            f"{tracking['setpoint_rate_hz']:.1f} Hz): rotation angle to the setpoint "
            f"{tracking['angle_rmse_deg']:.3f}° RMS, roll {tracking['roll_rmse_deg']:.3f}°, "
            f"pitch {tracking['pitch_rmse_deg']:.3f}° RMS. Not the same disturbances as the "
            "cells above: the log's own flight, not a scenario.\n"
        )
        lines.append(_steps_md(tracking))
    if gate["denoiser"] == "classic":
        lines.append(
            "## iMPC and IMU⁺+MPC on this twin\n\nThe twin's never-worse gate kept the classic "
            f"IMU ({gate['why']}), so iMPC (the twin's parameters and its denoiser) is IMU+MPC⁺ "
            "(twin) above flight for flight, and IMU⁺+MPC is IMU+MPC (nominal). PPO: not "
            "trained for this twin (`train_ppo` trains on the Iris).\n"
        )
    else:
        lines.append(
            "## Not flown\n\niMPC and IMU⁺+MPC: the gate took a real-log denoiser (`train_real`), "
            "which learned the log's own sensor; the twin's IMU is a noise model of the grade in "
            "its vehicle file, so that correction does not apply to it. PPO: not trained for "
            "this twin.\n"
        )
    return "\n".join(lines)


__all__ = ["SECTION", "load_config", "run"]
