"""Never worse on gusts nobody tuned on: the learned IMU against classic on a held-out gust set.

The fall-back gate's margin and hold (``train.trainer.fallback_*``) were chosen looking at the
eval grid (docs/TRAINING.md). This flies a gust set that neither training nor that choice
saw: impulse and step gusts at speeds between the eval's (12.5 / 17.5 / 22.5 / 27.5 m/s),
from *both* directions (the eval flies impulses against and steps along the heading), a gust
starting at 0.5 s (eval: 0.2 s) that lasts 0.2 s (impulse) or 0.5 s (step), on another stage
seed (777, eval: 4242). Rows: IMU+MPC (classic), IMU⁺+MPC, iMPC, IMU(start)+MPC and
IMU⁺(start)+MPC, all at the eval's initial guess.

Prints per cell the mean attitude-estimation error (1e-3 rad) over the seeds that kept
control, and per row the cells where it is above classic (the issue's "never worse").

Usage: ``python benchmarks/fallback_holdout.py [MODELS_DIR] [SEEDS]`` (defaults:
``paths.models_dir`` of pipeline/params.yaml, 10 seeds; run after ``dvc repro``).
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

from impc.control.mpc import MPCConfig
from impc.evaluation.grid import Cell, fly_cells
from impc.evaluation.names import Variant
from impc.evaluation.variants import load
from impc.report.paper import VARIANT_LABELS
from impc.report.tables import aggregate
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario
from impc.sim.vehicle_file import load_vehicle
from impc.sim.wind import WindDirection
from impc.stages.eval import load_config

SPEEDS_M_S = (12.5, 17.5, 22.5, 27.5)
STAGE_SEED = 777
ROWS = (Variant.IMU_MPC, Variant.IMU_PLUS_MPC, Variant.IMPC, Variant.IMU_START_MPC,
        Variant.IMU_PLUS_START_MPC)  # fmt: skip


def held_out_cells(scenarios_dir: Path) -> list[Cell]:
    """The gust cells of the module docstring (kind ``<impulse|step>_<against|along>``)."""
    cells = []
    for kind, duration_s in (("impulse", 0.2), ("step", 0.5)):
        base = load_scenario(scenarios_dir / f"{kind}_10.yaml")
        for direction in WindDirection:
            for speed in SPEEDS_M_S:
                wind = base.wind.model_copy(update={"speed_m_s": speed, "start_s": 0.5,
                                                    "duration_s": duration_s,
                                                    "direction": direction})  # fmt: skip
                sc = base.model_copy(update={"name": f"{kind}_{direction.value}", "wind": wind})
                cells.append(Cell(f"{kind}_{direction.value}", speed, sc))
    return cells


def main() -> None:
    cfg, paths = load_config(Path("pipeline/params.yaml"))
    models = Path(sys.argv[1]) if len(sys.argv) > 1 else paths.models_dir
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else cfg.seeds_per_cell
    vehicle = load_vehicle(paths.vehicle_file)
    truth = vehicle.airframe
    guess = truth.scaled(cfg.mass_factor, cfg.inertia_factor)
    flyables = [load(v, models, guess, MPCConfig()) for v in ROWS]
    cells = held_out_cells(paths.scenarios_dir)
    t0 = time.perf_counter()
    flown = fly_cells(flyables, cells, seeds, truth, SimConfig(imu=vehicle.imu), STAGE_SEED)
    wall_s = time.perf_counter() - t0
    means: dict[str, dict[str, float | None]] = {}
    for v, (df, _) in zip(ROWS, flown, strict=True):
        for r in aggregate(df).to_dicts():
            m = r["imu_rmse_rad_mean"]
            means.setdefault(f"{r['kind']} {r['level']:g}", {})[v.value] = (
                m if m is not None and m == m else None
            )
    print(f"# held-out gusts: {len(cells)} cells x {seeds} seeds, stage seed {STAGE_SEED} "
          f"({platform.node()}, {time.strftime('%Y-%m-%d')}, {wall_s:.0f} s)\n")  # fmt: skip
    labels = [VARIANT_LABELS[v.value] for v in ROWS]
    print("| cell (m/s) | " + " | ".join(labels) + " |")
    print("|---" * (len(ROWS) + 1) + "|")
    for cell, m in means.items():
        vals = " | ".join("✗" if m.get(v.value) is None else f"{m[v.value]:.3f}" for v in ROWS)
        print(f"| {cell} | {vals} |")
    print()
    for v in ROWS[1:]:
        both = {c: m for c, m in means.items() if m.get(v.value) is not None and m["imu_mpc"]}
        above = [c for c, m in both.items() if m[v.value] > m["imu_mpc"]]  # type: ignore[operator]
        verdict = "no higher than classic in" if not above else f"ABOVE classic in {above} of"
        print(f"- {VARIANT_LABELS[v.value]}: {verdict} {len(both)} cells flown by both")


if __name__ == "__main__":
    main()
