"""What the out-of-distribution fall-back costs the onboard estimator per 50 Hz step.

Times :class:`~impc.imperative.onboard.DenoisedStrapdown` ``update_block`` on one control
period (4 samples at 200 Hz) with the model's ``input_envelope`` and without it, at B = 1
(one vehicle, as flown) and B = 100 (an eval shard); median of 2,000 blocks after 50 warm-up
ones, on the raw IMU of a hover-like flight. Needs a trained ``imu_plus`` model.

Run: ``python benchmarks/fallback_bench.py [--model datasets/models/imu_plus]``.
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

import numpy as np
import torch

from impc.imperative.onboard import DenoisedStrapdown, load_denoiser, load_envelope


def _median_ms(est: DenoisedStrapdown, gyro: np.ndarray, accel: np.ndarray) -> float:
    times = []
    for k in range(2050):
        i = (4 * k) % (gyro.shape[1] - 4)
        t0 = time.perf_counter()
        est.update_block(gyro[:, i : i + 4], accel[:, i : i + 4], 0.005)
        if k >= 50:
            times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", type=Path, default=Path("datasets/models/imu_plus"))
    folder = ap.parse_args().model
    torch.set_num_threads(1)
    now = dt.datetime.now(dt.UTC).isoformat(timespec="minutes")
    load = os.getloadavg()[0]
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; load {load:.2f}; {now}")
    net = load_denoiser(folder)
    env = load_envelope(folder, net)
    if env is None:
        raise SystemExit(f"{folder}: the model has no input_envelope")
    rng = np.random.default_rng(0)
    print("| B | without envelope, ms | with envelope, ms | extra |")
    print("|---|---|---|---|")
    for B in (1, 100):
        gyro = 0.02 * rng.normal(size=(B, 1000, 3))
        accel = np.array([0.0, 0.0, 9.80665]) + 0.05 * rng.normal(size=(B, 1000, 3))
        R0 = np.repeat(np.eye(3)[None], B, 0)
        v0 = p0 = np.zeros((B, 3))
        plain = _median_ms(DenoisedStrapdown(net, R0, v0, p0), gyro, accel)
        gated = _median_ms(DenoisedStrapdown(net, R0, v0, p0, env), gyro, accel)
        print(f"| {B} | {plain:.3f} | {gated:.3f} | {100 * (gated / plain - 1):+.0f} % |")


if __name__ == "__main__":
    main()
