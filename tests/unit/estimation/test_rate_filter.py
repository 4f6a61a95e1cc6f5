"""Steady-state Kalman rate filter (impc.estimation.rate_filter) against its own theory.

On a synthetic random-walk rate with a known torque drive and white gyro noise: the gain is
the limit of the Riccati recursion, the filtered error has the steady posterior variance,
and the innovations are white at the optimal gain (they are not with the raw samples).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from impc.estimation.rate_filter import filtered_rates, steady_gain

J = torch.diag(torch.tensor([0.03, 0.03, 0.055], dtype=torch.float64))
DT = 0.005
ARW, PROC = 2.3e-5, 2.76e-3  # rad/√s, rad/s/√s: the defaults' order of magnitude


def test_steady_gain_is_the_limit_of_the_riccati_recursion() -> None:
    q, r = PROC**2 * DT, ARW**2 / DT
    P = 1.0
    for _ in range(500):
        pm = P + q
        k = pm / (pm + r)
        P = (1 - k) * pm
    assert steady_gain(ARW, PROC, DT) == pytest.approx(k, rel=1e-12)
    assert steady_gain(0.0, PROC, DT) == 1.0
    with pytest.raises(ValueError, match="process noise 0"):
        steady_gain(ARW, 0.0, DT)
    with pytest.raises(ValueError, match="gyro_white_rad_sqrt_s"):
        steady_gain(float("nan"), PROC, DT)


def _synthetic(n: int = 20000, F: int = 3) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Truth rates, gyro samples and per-sample torques (a ZOH torque per 4 samples)."""
    rng = np.random.default_rng(7)
    tau = np.repeat(rng.normal(0.0, 2e-3, (F, n // 4, 3)), 4, axis=1)
    Jinv = np.linalg.inv(J.numpy())
    z = np.zeros((F, n, 3))
    w = rng.normal(0.0, PROC * math.sqrt(DT), (F, n, 3))
    for s in range(1, n):
        zp = z[:, s - 1]
        gyro = np.cross(zp, zp @ J.numpy().T)  # the filter uses the samples here: tiny gap
        z[:, s] = zp + (tau[:, s] - gyro) @ Jinv.T * DT + w[:, s]
    y = z + rng.normal(0.0, ARW / math.sqrt(DT), (F, n, 3))
    return torch.from_numpy(z), torch.from_numpy(y), torch.from_numpy(tau)


def test_filter_reaches_the_steady_posterior_and_white_innovations() -> None:
    z, y, tau = _synthetic()
    k = steady_gain(ARW, PROC, DT)
    zhat = filtered_rates(y, tau, J, k, DT)
    q, r = PROC**2 * DT, ARW**2 / DT
    p_post = (1 - k) * 0.5 * (q + math.sqrt(q * q + 4 * q * r))
    err = (zhat - z)[:, 100:]
    assert float(err.pow(2).mean().sqrt()) == pytest.approx(math.sqrt(p_post), rel=0.03)
    assert float(err.pow(2).mean()) < 0.5 * r  # better than the raw sample (variance r)

    def lag1(gain: float) -> float:
        zh = filtered_rates(y, tau, J, gain, DT)
        jinv = torch.linalg.inv(J)
        pred = (
            zh[:, :-1]
            + (tau[:, 1:] - torch.cross(y[:, :-1], y[:, :-1] @ J.T, dim=-1)) @ jinv.T * DT
        )
        e = (y[:, 1:] - pred)[:, 100:]
        e = e - e.mean(1, keepdim=True)
        return float((e[:, 1:] * e[:, :-1]).mean() / e.pow(2).mean())

    assert abs(lag1(k)) < 0.03
    # raw samples as the start (κ = 1): the innovation y_s − y_{s-1} − aΔ is an MA(1)
    assert lag1(1.0) < -0.25


def test_gain_one_returns_the_samples_and_shapes_are_checked() -> None:
    _, y, tau = _synthetic(n=40, F=1)
    assert torch.equal(filtered_rates(y, tau, J, 1.0, DT), y)
    with pytest.raises(ValueError, match=r"\(F, n, 3\)"):
        filtered_rates(y[0], tau[0], J, 0.5, DT)
