"""Per-control-step runtime of each variant in the closed loop, and the rate it sustains.

Paper §4 (Efficiency): iMPC runs at 50 Hz with a 200 Hz IMU, its runtime within 10 % of
IMU+MPC's. Flies one 5 s flight from 20° per variant (B = 1) with the trained models of
``paths.models_dir`` (run ``dvc repro`` first) and times the controller call and the
onboard estimator per 50 Hz step (median after five warm-up steps).

Run: ``python benchmarks/eval_runtime_bench.py [--params pipeline/params.yaml]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
from pathlib import Path

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.grid import step_runtime_ms
from impc.evaluation.variants import load
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario
from impc.stages.eval import load_config


def main() -> None:
    """Print the runtime table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--params", type=Path, default=Path("pipeline/params.yaml"))
    cfg, paths = load_config(ap.parse_args().params)
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; date {dt.date.today().isoformat()}")  # fmt: skip
    truth = VehicleParams()
    guess = truth.scaled(cfg.mass_factor, cfg.inertia_factor)
    scenario = load_scenario(paths.scenarios_dir / "tilt_20.yaml")
    rows = []
    for v in cfg.variants:
        fl = load(v, paths.models_dir, guess, MPCConfig())
        ctrl, est = step_runtime_ms(fl, scenario, truth, SimConfig(), cfg.seed)
        rows.append((v.value, ctrl, est, ctrl + est))
    base = next((r[3] for r in rows if r[0] == "imu_mpc"), None)
    print(f"{'variant':<14}{'controller ms':>15}{'estimator ms':>14}{'step ms':>10}"
          f"{'rate Hz':>10}{'vs IMU+MPC':>12}")  # fmt: skip
    for name, c, e, t in rows:
        rel = f"{100 * (t / base - 1):+.0f} %" if base else ""
        print(f"{name:<14}{c:>15.3f}{e:>14.3f}{t:>10.3f}{1e3 / t:>10.0f}{rel:>12}")


if __name__ == "__main__":
    main()
