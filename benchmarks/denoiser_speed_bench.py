"""Denoiser training: today's settings vs the previous ones, same data, same run (issue 18).

Both train the ``imu_plus`` denoiser (AirIMU supervision) on the flights of
``datasets/sim/train`` and score it on the held-out ``datasets/sim/test`` flights (attitude
RMSE of the denoised integration / the classic one, :func:`impc.imperative.trainer.
attitude_rmse_rad`). The settings differ only in the three the speed work changed:

* previous: float64 network, every logged step in each of the 400 iterations, lr 1e-3;
* today (``pipeline/params.yaml``): float32 network (the correction is added and integrated
  in float64), a seeded random 4,096 of the steps per iteration (the network runs on those
  steps' periods only), lr 2e-3.

Printed: wall time per iteration and for the whole run (``--iterations``; the previous
settings' whole run is extrapolated from its per-iteration time when ``--baseline-iterations``
is below it), the ratio, and both held-out ratios.

Run: ``python benchmarks/denoiser_speed_bench.py [--iterations 400] [--baseline-iterations 20]``.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime as dt
import os
import platform
import time
from pathlib import Path

import torch

from impc.imperative.config import DenoiserConfig, TrainerConfig
from impc.imperative.dataset import StepData, load_steps
from impc.imperative.trainer import attitude_rmse_rad, corrected_imu, train


def _run(data: StepData, test: StepData, cfg: TrainerConfig) -> tuple[float, float]:
    """(seconds per iteration, held-out attitude RMSE / classic)."""
    t0 = time.perf_counter()
    state = train(data, cfg)
    per_it = (time.perf_counter() - t0) / cfg.iterations
    with torch.no_grad():
        ratio = attitude_rmse_rad(test, corrected_imu(state, test)) / attitude_rmse_rad(
            test, test.imu
        )
    return per_it, ratio


def main() -> None:
    """Train both settings and print the comparison."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", type=Path, default=Path("datasets/sim"))
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--baseline-iterations", type=int, default=400)
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f};"
          f" torch {torch.__version__}; {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")  # fmt: skip
    data = load_steps(args.sim / "train", need_truth=True)
    test = load_steps(args.sim / "test", need_truth=True)
    print(f"{data.n_steps} train steps, {test.n_steps} held-out steps")
    new = TrainerConfig(variant="imu_plus", iterations=args.iterations,
                        network_steps_per_batch=4096, lr_network=2e-3)  # fmt: skip
    old = TrainerConfig(variant="imu_plus", iterations=args.baseline_iterations,
                        steps_per_batch=0, lr_network=1e-3,
                        denoiser=DenoiserConfig(dtype="float64"))  # fmt: skip
    per_its = []
    for name, cfg in (("previous (float64, all steps, lr 1e-3)", old),
                      ("today (float32, 4,096 steps, lr 2e-3)", new)):  # fmt: skip
        per_it, ratio = _run(data, test, cfg)
        per_its.append(per_it)
        print(f"{name}: {per_it * 1e3:.1f} ms/iteration over {cfg.iterations} iterations, "
              f"400 iterations {per_it * 400:.1f} s, held-out attitude RMSE / classic {ratio:.4f}"
              + ("" if cfg.iterations == 400 else " (ratio of a shortened run)"))  # fmt: skip
        print(f"  load after: {os.getloadavg()[0]:.1f}")
    print(f"speed-up per iteration (previous / today): {per_its[0] / per_its[1]:.1f}x")


if __name__ == "__main__":
    main()
