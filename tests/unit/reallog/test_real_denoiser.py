"""Real-log learning on a synthetic log with known gains and a known gyro bias."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from impc.errors import LogError
from impc.io.flight import FlightLog, ImuSeries, StateSeries, WrenchSeries
from impc.reallog.attitude import (
    RealAttitudeConfig,
    attitude_report,
    train_supervised,
    truth_track,
)
from impc.reallog.effectiveness import EffectivenessConfig, steps_from_log
from impc.reallog.replay import RealReplayConfig, replay_data, replay_report, train_replay
from impc.reallog.steps import imu_track, period_means, periods_between, preintegrate_periods

G_TAU = np.array([6.0, 5.0, 2.0])  # rad/s² per unit
G_T = 19.0  # m/s² per unit
BIAS = np.array([0.02, -0.015, 0.01])  # rad/s, constant gyro bias
SMALL = {"encoder_width": 16, "decoder_width": 16, "gyro_scale_rad_s": 0.05}


def _flight(seconds: float = 12.0, seed: int = 0, truth: bool = True) -> FlightLog:
    """1 kHz truth; IMU at ~200 Hz with jitter (ω + bias + noise); control at 50 Hz."""
    rng = np.random.default_rng(seed)
    n_c = int(seconds * 50)
    u = np.concatenate((0.5 + 0.05 * rng.standard_normal((n_c, 1)),
                        0.3 * rng.standard_normal((n_c, 3))), -1)  # fmt: skip
    dt = 1e-3
    omega, R = np.zeros(3), Rotation.identity()
    t_f, w_f, R_f = [], [], []
    for k in range(n_c * 20):
        omega = omega + (G_TAU * u[k // 20, 1:] - 0.5 * omega) * dt  # damped: stays bounded
        R = R * Rotation.from_rotvec(omega * dt)
        t_f.append((k + 1) * 1_000_000)
        w_f.append(omega.copy())
        R_f.append(R)
    t_f = np.array(t_f, dtype=np.int64)
    idx = np.arange(4, len(t_f), 5) + rng.integers(-1, 2, size=len(range(4, len(t_f), 5)))
    idx = np.unique(np.clip(idx, 0, len(t_f) - 1))
    gyro = np.array(w_f)[idx] + BIAS + 2e-3 * rng.standard_normal((len(idx), 3))
    u_imu = u[np.minimum(idx // 20, n_c - 1)]
    accel = np.stack((np.zeros(len(idx)), np.zeros(len(idx)), G_T * u_imu[:, 0]), -1)
    accel += 0.05 * rng.standard_normal(accel.shape)
    t_c = np.arange(n_c, dtype=np.int64) * 20_000_000
    zeros = np.zeros((n_c, 3))
    ctrl = WrenchSeries(t_c, np.concatenate((zeros[:, :2], u[:, :1]), -1), u[:, 1:])
    gt = None
    if truth:
        g = np.arange(0, len(t_f), 10)  # 100 Hz
        q = np.array([R_f[i].as_quat(scalar_first=True) for i in g])
        z = np.zeros((len(g), 3))
        gt = StateSeries(t_f[g], z, q, z, np.array(w_f)[g])
    return FlightLog(ImuSeries(t_f[idx], gyro, accel), {}, control=ctrl, ground_truth=gt)


def test_periods_match_effectiveness_steps_and_preintegration() -> None:
    flight = _flight(4.0)
    track = imu_track(flight)
    assert flight.control is not None
    periods, _ = periods_between(track.t_ns, flight.control.t_ns)
    steps = steps_from_log(flight)
    m = period_means(track.imu, periods).numpy()
    np.testing.assert_allclose(m[:, :3], steps.omega, atol=1e-12)
    np.testing.assert_allclose(m[:, 3:], steps.accel, atol=1e-12)
    # padded periods integrate like their real samples alone (padding is 1 ns)
    pre = preintegrate_periods(track.imu, track.dt_s, periods)
    k = int(torch.argmin(periods.count))
    sel = periods.index[k][periods.valid[k]]
    ref = Rotation.identity()
    for i in sel.tolist():
        ref = ref * Rotation.from_rotvec(track.imu[i, :3].numpy() * float(track.dt_s[i]))
    np.testing.assert_allclose(pre.delta_R[k].numpy(), ref.as_matrix(), atol=1e-8)


def test_replay_recovers_gains_and_reports_heldout() -> None:
    flight = _flight()
    eff = EffectivenessConfig()
    data = replay_data(flight)
    cfg = RealReplayConfig(iterations=15, pairs_per_batch=256, denoiser=SMALL)
    res = train_replay(data, eff, cfg)
    g = res.gains
    assert g.thrust == pytest.approx(G_T, rel=0.02)
    np.testing.assert_allclose(g.torque, G_TAU, rtol=0.05)
    rep = replay_report(data, res, eff)
    raw = rep["heldout_vs_raw_imu"]
    assert isinstance(raw, dict)
    assert raw["heldout_steps"] > 100
    # the accel noise averaged over a period, plus IMU jitter across control boundaries
    assert raw["specific_force_rmse_m_s2"] < 0.2
    again = train_replay(data, eff, cfg)  # deterministic
    assert again.curves == res.curves


def test_supervised_denoiser_removes_gyro_bias_on_heldout() -> None:
    tt = truth_track(_flight(), "synthetic", 0.25)
    cfg = RealAttitudeConfig(iterations=80, lr_network=1e-2, window_samples=10, denoiser=SMALL)
    before = attitude_report(tt, None)
    den, curves = train_supervised(tt, cfg)
    after = attitude_report(tt, den)
    b, a = before["heldout_rmse_rad"], after["heldout_rmse_rad"]
    assert isinstance(b, dict)
    assert isinstance(a, dict)
    assert b["before"] == b["after"]  # no network: the classic integrator
    # 3 s held out at |bias| 0.027 rad/s: the raw drift is ≈ 0.047 rad RMS
    assert 0.03 < b["before"] < 0.07
    assert a["after"] < 0.3 * b["before"]
    assert curves[-1]["loss"] < 0.2 * curves[0]["loss"]
    assert after["heldout_s"] == pytest.approx(3.0, abs=0.05)


def test_no_ground_truth_is_one_line_error() -> None:
    with pytest.raises(LogError) as err:
        truth_track(_flight(2.0, truth=False), "px4_real_flight_stabilized", 0.2)
    msg = str(err.value)
    assert msg.startswith("px4_real_flight_stabilized: no ground truth for the attitude RMSE")
    assert "\n" not in msg
