"""Eval stage wall time with and without the AHRS rows, and their attitude-estimation error.

Runs ``impc.stages.eval.run`` on the full grid of ``pipeline/params.yaml`` (or fewer seeds)
twice: the variants that need no trained model (IMU+MPC), then the same plus the three
AHRS filters (Madgwick, Mahony, Fusion + the same MPC). Prints both wall times and, per
cell, the mean attitude-estimation error (1e-3 rad, as metrics.json) of IMU+MPC and of each
filter. Usage::

    python benchmarks/ahrs_eval_bench.py [--seeds 10] [--library-flights 4] [--reference M]

``--reference``: the ``metrics.json`` of a full eval (e.g. ``datasets/reports/`` after
``dvc repro``): its IMU⁺+MPC and iMPC columns are printed beside, and its IMU+MPC column is
compared with ours (equal: the same flights, so the rows compare).

Also times one 5 s flight (1,000 samples at 200 Hz) per filter through the vectorised update
(``engine batched``, what eval flies) and through the ``ahrs`` library's own per-sample
``updateIMU`` (``engine library``), per flight, for a batch of ``--library-flights``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASE = ["imu_mpc"]
AHRS = ["madgwick_mpc", "mahony_mpc", "fusion_mpc"]
LEARNED = ["imu_plus_mpc", "impc"]


def _run(variants: list[str], seeds: int, out: Path) -> tuple[float, dict[str, object]]:
    from impc.stages import eval as stage

    cfg, paths = stage.load_config(
        REPO / "pipeline" / "params.yaml", [f"variants={variants}", f"seeds_per_cell={seeds}"]
    )
    paths = paths.model_copy(update={"reports_dir": out})
    t0 = time.perf_counter()
    metrics = stage.run(cfg, paths)
    return time.perf_counter() - t0, metrics


def _engines(library_batch: int, batch: int = 290) -> None:
    """Seconds per 5 s hovering flight of each filter: the vectorised engine (and Fusion) at
    the eval's batch of 290 flights, the ``ahrs`` library at ``library_batch`` flights."""
    import numpy as np

    from impc.estimation.ahrs import AhrsConfig, Engine, FilteredStrapdown, FilterKind

    rng = np.random.default_rng(0)
    gyro = 0.3 * rng.normal(size=(batch, 1000, 3))
    accel = np.array([0.0, 0.0, 9.81]) + 0.5 * rng.normal(size=(batch, 1000, 3))
    for kind in FilterKind:
        engines = [Engine.BATCHED] if kind is FilterKind.FUSION else list(Engine)
        for engine in engines:
            b = library_batch if engine is Engine.LIBRARY else batch
            R0, z = np.repeat(np.eye(3)[None], b, 0), np.zeros((b, 3))
            est = FilteredStrapdown(kind, R0, z, z, AhrsConfig(engine=engine))
            t0 = time.perf_counter()
            for k in range(0, 1000, 4):  # 50 Hz blocks of 4 samples, as the simulator
                est.update_block(gyro[:b, k : k + 4], accel[:b, k : k + 4], 0.005)
            per = (time.perf_counter() - t0) / b
            print(f"{kind.value} {engine.value}: {1e3 * per:.2f} ms per flight (batch {b})")


def _fmt(m: dict[str, float]) -> str:
    """Mean attitude-estimation error (1e-3 rad, over the flights that kept control), lost."""
    e = m["imu_rmse_rad_mean"]
    return f"{'—' if e is None else f'{e:.2f}'} ({m['lost']} lost)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds per cell")
    ap.add_argument("--library-flights", type=int, default=4, help="batch of the engine timing")
    ap.add_argument("--reference", type=Path, default=None, help="metrics.json of a full eval")
    ap.add_argument("--save", type=Path, default=None, help="copy the AHRS run's report here")
    args = ap.parse_args()
    os.chdir(REPO)
    _engines(args.library_flights)
    with tempfile.TemporaryDirectory() as tmp:
        t_base, _ = _run(BASE, args.seeds, Path(tmp) / "base")
        t_all, metrics = _run(BASE + AHRS, args.seeds, Path(tmp) / "all")
        if args.save is not None:
            shutil.copytree(Path(tmp) / "all", args.save, dirs_exist_ok=True)
    print(f"load {os.getloadavg()[0]:.2f}; seeds/cell {args.seeds}")
    print(f"eval wall: {t_base:.1f} s ({BASE}), {t_all:.1f} s (+ {AHRS})")
    names = BASE + AHRS
    ref: dict[str, dict[str, dict[str, float]]] = {}
    if args.reference is not None:
        ref = json.loads(args.reference.read_text(encoding="utf-8"))
    learned = [v for v in LEARNED if v in ref]
    print("| cell | " + " | ".join(names + [f"{v} (reference)" for v in learned]) + " |")
    print("|---" * (len(names) + len(learned) + 1) + "|")
    cells = metrics["imu_mpc"]
    assert isinstance(cells, dict)
    for cell in cells:
        if cell.startswith("breaking"):
            continue
        row = []
        for v in names:
            row.append(_fmt(metrics[v][cell]))
        if (
            "imu_mpc" in ref
            and ref["imu_mpc"][cell]["imu_rmse_rad_mean"] != cells[cell]["imu_rmse_rad_mean"]
        ):
            row[0] += f" (reference: {ref['imu_mpc'][cell]['imu_rmse_rad_mean']:.2f})"
        row += [_fmt(ref[v][cell]) for v in learned]
        print(f"| {cell} | " + " | ".join(row) + " |")
    for v in names + learned:
        src = metrics if v in metrics else ref
        speeds = {k: src[v][f"breaking_speed_{k}_m_s"] for k in ("impulse", "step")}
        print(f"{v}: breaking speed (m/s) {speeds}")


if __name__ == "__main__":
    main()
