"""The twin's IMU from a stationary segment: known truth, the datasheet fallback, intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.stats import chi2

from impc.reallog.twin.config import ImuIdConfig
from impc.reallog.twin.imu import (
    RawImu,
    chi2_interval,
    edf_white_fm,
    identify_imu,
    stationary_segment,
)
from impc.sensors.imu import ImuModel
from impc.sensors.noise import ImuNoiseParams

G0 = 9.80665
RATE_HZ = 200.0
# A MEMS grade far from the Epson default, so a fallback would not pass by accident.
TRUTH = ImuNoiseParams(
    gyro_arw_deg_sqrt_h=0.3, gyro_bias_instability_deg_h=8.0, accel_vrw_m_s_sqrt_h=0.06,
    accel_bias_instability_ug=60.0, gyro_turn_on_bias_deg_s=0.3, accel_turn_on_bias_mg=20.0,
)  # fmt: skip


def _stationary(seconds: float, seed: int = 7) -> tuple[RawImu, np.ndarray]:
    """``seconds`` at rest, level, 200 Hz from :class:`ImuModel`; and its bias at the start
    (gyro 3, accel 3)."""
    model = ImuModel(TRUTH, [np.random.default_rng(seed)], unit_seed=1, rate_hz=RATE_HZ)
    bias0 = torch.cat(model.bias, -1)[0].numpy()
    n = int(seconds * RATE_HZ)
    omega = torch.zeros(1, n, 3, dtype=torch.float64)
    force = torch.zeros(1, n, 3, dtype=torch.float64)
    force[..., 2] = G0
    gyro, accel = model.measure_sequence(omega, force)
    t = 5.0 + np.arange(n) / RATE_HZ
    raw = RawImu(t, gyro[0].numpy(), accel[0].numpy(), (4.0, t[-1] + 1.0), "test")
    return raw, bias0


@pytest.fixture(scope="module")
def known() -> tuple[ImuNoiseParams, dict, np.ndarray]:  # type: ignore[type-arg]
    raw, bias0 = _stationary(60.0)
    params, report = identify_imu(raw, ImuIdConfig(), "unused")
    return params, report, bias0


def test_white_noise_density_within_10_percent_of_the_truth(
    known: tuple[ImuNoiseParams, dict, np.ndarray],  # type: ignore[type-arg]
) -> None:
    _, report, _ = known
    q = report["quantities"]
    for ax in "xyz":
        for key, true in (("gyro_arw", TRUTH.gyro_arw_deg_sqrt_h),
                          ("accel_vrw", TRUTH.accel_vrw_m_s_sqrt_h)):  # fmt: skip
            got = q[f"{key}_{ax}"]
            print(key, ax, got["value"] / true)
            assert abs(got["value"] / true - 1.0) < 0.10
            assert got["ci"][0] < true < got["ci"][1]
    assert report["segment_samples"] == 12_000
    assert report["segment_s"] == pytest.approx([5.0, 5.0 + 11_999 / RATE_HZ])


def test_biases_lie_within_their_intervals(
    known: tuple[ImuNoiseParams, dict, np.ndarray],  # type: ignore[type-arg]
) -> None:
    _, report, bias0 = known
    q = report["quantities"]
    for a, ax in enumerate("xyz"):
        lo, hi = q[f"gyro_bias_{ax}"]["ci"]
        assert lo < bias0[a] < hi
        white = 2 * 1.96 * TRUTH.gyro_white_rad_sqrt_s / math.sqrt(60.0)
        assert white < hi - lo < 4.0 * white  # white noise's width plus some drift, no blanket
    lo, hi = q["accel_bias_along_gravity"]["ci"]
    # What rest shows: |g + b| - g (b_z plus a second-order tilt-like part of b_x, b_y).
    along = float(np.linalg.norm(bias0[3:] + np.array([0.0, 0.0, G0]))) - G0
    assert lo < along < hi
    assert hi - lo < 0.01 * abs(along)
    assert report["accel_bias"]["identified"] == "along gravity only"


def test_bias_instability_is_an_upper_bound_in_a_minute(
    known: tuple[ImuNoiseParams, dict, np.ndarray],  # type: ignore[type-arg]
) -> None:
    """60 s is far too short for an 8 deg/h floor (white noise reaches it after minutes): B
    is the curve's last point / 0.664, flagged as an upper bound, and above the truth."""
    params, report, _ = known
    for ax in "xyz":
        b = report["quantities"][f"gyro_bias_instability_{ax}"]
        assert b["upper_bound"] is True
        assert b["value"] > TRUTH.gyro_bias_instability_deg_h
    worst = max(report["quantities"][f"gyro_arw_{ax}"]["value"] for ax in "xyz")
    assert params.gyro_arw_deg_sqrt_h == worst  # the vehicle file takes the largest axis
    ImuNoiseParams.model_validate(params.model_dump())  # a consistent bias model


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        (None, "the source is not a ULog"),
        (RawImu(np.arange(3000) / 200.0, np.zeros((3000, 3)), np.tile([0, 0, G0], (3000, 1)),
                None, "vehicle_status.arming_state: armed at its first message"),
         "no pre-arm stationary segment of >= 10 s in this log (arming from "
         "vehicle_status.arming_state: armed at its first message"),
        (RawImu(np.arange(3000) / 200.0, np.zeros((3000, 3)), np.tile([0, 0, G0], (3000, 1)),
                (0.0, 8.0), "actuator_armed.armed"),
         "longest stationary pre-arm run 8.00 s)"),
    ],
)  # fmt: skip
def test_no_pre_arm_segment_falls_back_to_the_datasheet(raw: RawImu | None, words: str) -> None:
    params, report = identify_imu(raw, ImuIdConfig(), "the source is not a ULog")
    assert params == ImuNoiseParams()
    assert report["source"] == "datasheet default (epson_g365)"
    assert words in report["why"]
    assert report["gyro_bias"]["identified"] is False


def test_moving_windows_are_not_stationary() -> None:
    """20 s at rest, 5 s turning at 1 rad/s, 20 s at rest: the longest run is one rest."""
    raw, _ = _stationary(45.0)
    t = raw.t_s - raw.t_s[0]
    raw.gyro[(t >= 20.0) & (t < 25.0), 2] += 1.0
    i0, i1 = stationary_segment(raw, ImuIdConfig())
    span = raw.t_s[i1 - 1] - raw.t_s[i0]
    assert 18.5 < span < 20.01
    assert not np.any((t[i0:i1] >= 20.0) & (t[i0:i1] < 25.0))


def test_chi2_interval_and_degrees_of_freedom() -> None:
    """White FM: edf ≈ 3(N-1)/(2m) for m ≫ 1; the interval is the χ² quantiles'."""
    assert edf_white_fm(12_001, 200) == pytest.approx(3 * 12_000 / 400 - 2 * 11_999 / 12_001,
                                                      rel=1e-4)  # fmt: skip
    lo, hi = chi2_interval(1.0, 88.0, 0.95)
    assert lo == pytest.approx(math.sqrt(88.0 / chi2.ppf(0.975, 88.0)))
    assert hi == pytest.approx(math.sqrt(88.0 / chi2.ppf(0.025, 88.0)))
    assert 0.85 < lo < 1.0 < hi < 1.2
