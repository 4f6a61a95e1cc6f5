"""What a gyro-bias correction can reach on the logged flights, without any network.

On the train and test splits of ``generate`` (default ``datasets/sim``), the attitude RMSE of
the strapdown integration (at the control instants, vs ground truth, the trainer's
``attitude_rmse_rad``) divided by the raw IMU's, when each flight's gyro loses:

* ``unit bias``: the IMU unit's exact turn-on bias (``ImuModel.unit_bias`` of
  ``generate.noise.imu_unit_seed``, known only to the simulator): the best any estimator
  that learns a fixed correction can do;
* ``start bias (n)``: the intercept at t = 0 of the line through the flight's first ``n``
  gyro samples (:mod:`impc.estimation.start_bias`); the first control period holds n = 4;
* ``own bias``: the flight's own mean of gyro minus true rate (an oracle: needs the truth).

Usage: ``python benchmarks/start_bias_floor.py [SIM_DIR]``; docs/TRAINING.md quotes it.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import sys
from pathlib import Path

import numpy as np
import torch

from impc.dynamics.state import OMEGA
from impc.estimation.start_bias import start_bias
from impc.imperative.dataset import StepData, load_steps
from impc.imperative.trainer import attitude_rmse_rad
from impc.sensors.imu import ImuModel
from impc.sensors.noise import ImuNoiseParams
from impc.stages.generate import load_config


def _less(data: StepData, bias: torch.Tensor) -> torch.Tensor:
    imu = data.imu.clone()
    imu[..., :3] -= bias[:, None] if bias.ndim == 2 else bias
    return imu


def _own_bias(data: StepData) -> torch.Tensor:
    assert data.truth is not None
    assert data.truth_next is not None
    res = data.window()[..., :3].mean(1) - 0.5 * (data.truth[:, OMEGA] + data.truth_next[:, OMEGA])
    F = data.imu.shape[0]
    total = torch.zeros(F, 3, dtype=torch.float64).index_add_(0, data.flight, res)
    count = torch.zeros(F, dtype=torch.float64).index_add_(
        0, data.flight, torch.ones(data.n_steps, dtype=torch.float64)
    )
    return total / count[:, None]


def main() -> None:
    sim = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("datasets/sim")
    cfg, _ = load_config(Path("pipeline/params.yaml"))
    imu = ImuModel(ImuNoiseParams(), [np.random.default_rng(0)], cfg.noise.imu_unit_seed)
    unit = imu.unit_bias[0]
    print("| split | flights | unit bias | start bias (2) | (3) | (4) | (6) | own bias |")
    print("|---|---|---|---|---|---|---|---|")
    for split in ("train", "test"):
        data = load_steps(sim / split, need_truth=True)
        classic = attitude_rmse_rad(data, data.imu)

        def ratio(bias: torch.Tensor, d: StepData = data, c: float = classic) -> str:
            return f"{attitude_rmse_rad(d, _less(d, bias)) / c:.3f}"

        starts = [
            ratio(torch.from_numpy(start_bias(data.imu[:, :n, :3].numpy()))) for n in (2, 3, 4, 6)
        ]
        print(f"| {split} | {len(data.names)} | {ratio(unit)} | {' | '.join(starts)} "
              f"| {ratio(_own_bias(data))} |")  # fmt: skip


if __name__ == "__main__":
    main()
