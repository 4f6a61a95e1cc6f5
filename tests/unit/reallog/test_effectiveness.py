"""Effectiveness gains: known gains recovered from a synthetic log; the real PX4 flight."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impc.reallog.effectiveness import (
    EffectivenessConfig,
    fit_gains,
    fit_report,
    steps_from_arrays,
)


def _synthetic(seed: int = 0) -> tuple[np.ndarray, ...]:
    """20 s at 200 Hz IMU / 50 Hz control: ω̇ = g_τ u_τ + c_τ, f_z = g_T u_T, noisy gyro."""
    rng = np.random.default_rng(seed)
    n_c, per = 1000, 4
    u = np.concatenate((0.5 + 0.1 * rng.standard_normal((n_c, 1)),
                        0.2 * rng.standard_normal((n_c, 3))), -1)  # fmt: skip
    g_tau, c_tau, g_t = np.array([30.0, 25.0, 8.0]), np.array([0.1, -0.2, 0.05]), 19.0
    dt = 0.005
    omega = np.zeros(3)
    gyro, accel = [], []
    for k in range(n_c):
        for _ in range(per):
            omega = omega + (g_tau * u[k, 1:] + c_tau) * dt
            gyro.append(omega + 1e-3 * rng.standard_normal(3))
            accel.append(np.array([0.0, 0.0, g_t * u[k, 0]]) + 0.05 * rng.standard_normal(3))
    t_imu = (np.arange(n_c * per) * dt * 1e9).astype(np.int64)
    t_ctrl = (np.arange(n_c + 1) * per * dt * 1e9).astype(np.int64)
    return t_imu, np.array(gyro), np.array(accel), t_ctrl, np.vstack((u, u[-1:]))


def test_known_gains_are_recovered() -> None:
    steps = steps_from_arrays(*_synthetic())
    assert steps.n == 1000
    cfg = EffectivenessConfig()
    g = fit_gains(steps, cfg)
    assert g.thrust == pytest.approx(19.0, rel=0.01)
    np.testing.assert_allclose(g.torque, [30.0, 25.0, 8.0], rtol=0.02)
    np.testing.assert_allclose(g.torque_offset, [0.1, -0.2, 0.05], atol=0.03)
    rep = fit_report(steps, cfg)
    init, fit = rep["heldout_initial"], rep["heldout_fitted"]
    assert isinstance(init, dict)
    assert isinstance(fit, dict)
    assert fit["heldout_steps"] == 200
    assert fit["omega_rmse_rad_s"] < 0.5 * init["omega_rmse_rad_s"]
    assert fit["specific_force_rmse_m_s2"] < 0.5 * init["specific_force_rmse_m_s2"]


def test_real_px4_flight_fit(ingested_samples: Path) -> None:
    from impc.io.reader import read_flight
    from impc.reallog.effectiveness import steps_from_log

    steps = steps_from_log(read_flight(ingested_samples / "px4_real_flight_stabilized"))
    rep = fit_report(steps, EffectivenessConfig())
    init, fit = rep["heldout_initial"], rep["heldout_fitted"]
    assert isinstance(init, dict)
    assert isinstance(fit, dict)
    # thrust: hover (mean f_z ≈ g0) at a mean setpoint of ≈ 0.63 → g_T ≈ 15.5 m/s² per unit
    assert rep["thrust_gain_m_s2"] == pytest.approx(15.45, rel=0.02)
    assert fit["specific_force_rmse_m_s2"] < 0.7 * init["specific_force_rmse_m_s2"]
    # rate: measured 0.0399 → 0.0332 rad/s (vibration dominates what is left)
    assert fit["omega_rmse_rad_s"] < 0.9 * init["omega_rmse_rad_s"]
