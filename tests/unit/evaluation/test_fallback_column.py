"""The learned IMU's fall-back rate: from the model folder to the flights' rows and tables."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import torch
from safetensors.torch import save_file

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.variants import Variant, load
from impc.imperative.denoiser import DenoiserConfig, ImuDenoiser
from impc.imperative.envelope import InputEnvelope
from impc.report.tables import aggregate, table1, table2


def _row(variant: str, kind: str, level: float, rate: float) -> dict[str, object]:
    return {
        "variant": variant, "kind": kind, "level": level, "seed": 0, "settling_time_s": 0.3,
        "rmse_deg": 2.0, "rmse_after_settle_deg": 0.5, "sse_deg": 0.2, "imu_rmse_rad": 0.007,
        "lost_control": False, "fallback_rate": rate,
    }  # fmt: skip


def test_tables_show_the_mean_rate_in_percent_and_nothing_for_classic() -> None:
    flights = pl.DataFrame(
        [_row("imu_plus_mpc", k, 20.0, r) for k in ("initial", "impulse") for r in (0.0, 0.05)]
        + [_row("imu_mpc", k, 20.0, math.nan) for k in ("initial", "impulse")]
    )
    agg = aggregate(flights)
    t1 = {r["method"]: r for r in table1(agg, ["imu_mpc", "imu_plus_mpc"]).to_dicts()
          if r["initial (°)"] == 20}  # fmt: skip
    assert t1["IMU⁺+MPC"]["IMU fall-back (%)"] == "2.5"
    assert t1["IMU+MPC"]["IMU fall-back (%)"] == ""
    t2 = {r["method"]: r for r in table2(agg, ["imu_mpc", "imu_plus_mpc"], [20]).to_dicts()}
    assert t2["IMU⁺+MPC"]["impulse IMU fall-back (%)"] == "2.5"
    assert t2["IMU⁺+MPC"]["step IMU fall-back (%)"] == ""  # no step flight flown


def _model(folder: Path, envelope: InputEnvelope | None) -> ImuDenoiser:
    cfg = DenoiserConfig(window=2)
    torch.manual_seed(0)
    net = ImuDenoiser(cfg)
    folder.mkdir()
    save_file({f"denoiser.{k}": v.contiguous() for k, v in net.state_dict().items()},
              str(folder / "weights.safetensors"))  # fmt: skip
    snap = {"trainer": {"denoiser": cfg.model_dump(mode="json")}}
    (folder / "config.json").write_text(json.dumps(snap))
    learned = {} if envelope is None else {"input_envelope": envelope.to_json()}
    (folder / "learned_params.json").write_text(json.dumps(learned))
    return net


def test_the_variant_carries_the_rate_of_its_models_envelope(tmp_path: Path) -> None:
    # windows [ω, (f - g e_z)/g] of 2 samples: feature 0 is the older sample's ω_x
    env = InputEnvelope(
        mean=(0.0,) * 12, std=(1.0,) * 12, z_max=1.0, margin=0.0, ramp=1.0, hold_s=0.0
    )
    _model(tmp_path / "imu_plus", env)
    fl = load(Variant.IMU_PLUS_MPC, tmp_path, VehicleParams(), MPCConfig())
    assert fl.fallback_rate is not None
    assert fl.estimator is not None
    gyro = np.zeros((2, 4, 3))
    gyro[1, 2:, 0] = 1.5  # ω_x 1.5 rad/s from sample 2: α = (1.5 - 1) / 1 = 0.5 there
    accel = np.tile([0.0, 0.0, 9.80665], (2, 4, 1))
    assert fl.fallback_rate(gyro, accel, 0.005).tolist() == pytest.approx([0.0, 0.25])
    classic = load(Variant.IMU_MPC, tmp_path, VehicleParams(), MPCConfig())
    assert classic.fallback_rate is None


def test_a_model_without_an_envelope_never_falls_back(tmp_path: Path) -> None:
    _model(tmp_path / "imu_plus", None)
    fl = load(Variant.IMU_PLUS_MPC, tmp_path, VehicleParams(), MPCConfig())
    assert fl.estimator is not None
    assert fl.fallback_rate is None
