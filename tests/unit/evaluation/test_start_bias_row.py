"""IMU(start)+MPC: the classic integration of the gyro less each flight's start bias."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.start_bias import StartBiasStrapdown, start_bias
from impc.estimation.strapdown_fast import FastStrapdown
from impc.evaluation.grid import Cell, fly_cells
from impc.evaluation.names import MODEL_OF
from impc.evaluation.variants import Variant, load
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario

REPO = Path(__file__).parents[3]


def test_it_is_the_classic_strapdown_of_the_debiased_gyro() -> None:
    rng = np.random.default_rng(0)
    B, n = 2, 12
    gyro, accel = 0.1 * rng.normal(size=(B, n, 3)), 9.8 + rng.normal(size=(B, n, 3))
    R0, z = np.repeat(np.eye(3)[None], B, 0), np.zeros((B, 3))
    est, ref = StartBiasStrapdown(R0, z, z), FastStrapdown(R0, z, z)
    b = start_bias(gyro[:, :4])
    for k in range(0, n, 4):
        est.update_block(gyro[:, k : k + 4], accel[:, k : k + 4], 0.005)
        ref.update_block(np.ascontiguousarray(gyro[:, k : k + 4] - b[:, None]),
                         accel[:, k : k + 4], 0.005)  # fmt: skip
        assert np.array_equal(est.state12(), ref.state12())
    assert est.bias_rad_s is not None
    assert np.array_equal(est.bias_rad_s, b)


def test_in_closed_loop_it_takes_most_of_the_turn_on_bias_off() -> None:
    """Six 20° recoveries (5 s, the Epson IMU): the mean attitude error is below 0.6 of the
    classic integration's (measured 0.42; the eval's tilt cells, 10 seeds: 0.34-0.40). Not
    every flight gains: one of the six is at 1.73, its turn-on bias below the fit's noise."""
    truth = VehicleParams()
    assert MODEL_OF[Variant.IMU_START_MPC] is None
    fly = [load(v, Path("unused"), truth.scaled(1.5, 1.5), MPCConfig())
           for v in (Variant.IMU_MPC, Variant.IMU_START_MPC)]  # fmt: skip
    sc = load_scenario(REPO / "pipeline" / "scenarios" / "tilt_20.yaml")
    cells = [Cell("initial", 20.0, sc)]
    (classic, _), (start, _) = fly_cells(fly, cells, 6, truth, SimConfig(), 4242)
    assert not pl.concat([classic, start])["lost_control"].any()
    ratio = float(start["imu_rmse_rad"].mean()) / float(classic["imu_rmse_rad"].mean())
    per_flight = (start["imu_rmse_rad"] / classic["imu_rmse_rad"]).to_numpy()
    assert ratio < 0.6, ratio
    assert np.median(per_flight) < 0.5, per_flight
