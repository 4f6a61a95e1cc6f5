r"""Steady-state Kalman filter of the body rate: the start rate of the replay residual.

Why. In closed loop the controller acts on the gyro sample at ``t_k``: ``τ_k`` is a
function of ``y_k = ω_k + n_k``. A one-step residual ``y_{k+1} − F_θ(y_k, τ_k)`` carries
``−n_k``, so it is correlated with its own regressor ``τ_k`` and the least-squares inertia
is biased — badly where the torques only reject noise (hover: −20…−33 % on the default
dataset, docs/TRAINING.md). Starting from any estimate built from samples *before* ``t_k``
trades that for the process noise the controller reacted to (measured: +7…+13 %). The
prediction-error method's answer is the one-step-optimal predictor: start from the Kalman
estimate ``ẑ_k = E[ω_k | y_{≤k}]``; its prediction error is an innovation, uncorrelated with
everything known at ``t_k`` (``τ_k`` included), so the true ``J`` is a fixed point.

Model, per axis, per IMU sample ``s`` (period Δ, point samples):

.. math::
    z_s = z_{s-1} + a_s Δ + w_s,\quad a_s = J^{-1}(τ_s − y_{s-1} × J y_{s-1}),\quad
    y_s = z_s + n_s,

``w ~ N(0, q)``, ``q = σ_p² Δ`` (``σ_p``: angular-acceleration noise density, rad/s/√s),
``n ~ N(0, r)``, ``r = σ_g² / Δ`` (``σ_g``: gyro white-noise density, ARW in rad/√s). The
gyroscopic term uses the samples, not the estimate, so the filter is linear and runs as one
first-order IIR (:func:`scipy.signal.lfilter`). ``z`` tracks rate + gyro bias; the bias
cancels in the residual. The steady gain is

.. math::  κ = \frac{P^-}{P^- + r},\qquad P^- = \tfrac12\bigl(q + \sqrt{q^2 + 4 q r}\bigr).

The inertia's bias grows fast with an error in κ (measured on hover: κ × 1.5 → −12…−20 %,
× 0.5 → +23…+47 %), so σ_g and σ_p must be the noise the data really has: the IMU datasheet
(or the ``sensor_msgs/Imu`` covariance) and the plant's process noise.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.signal import lfilter
from torch import Tensor


def steady_gain(gyro_white_rad_sqrt_s: float, process_rad_s_sqrt_s: float, dt_s: float) -> float:
    """Steady-state Kalman gain κ ∈ (0, 1] of the random-walk rate model (module docstring).

    Args:
        gyro_white_rad_sqrt_s: gyro white-noise density σ_g (ARW), rad/√s.
        process_rad_s_sqrt_s: angular-acceleration noise density σ_p, rad/s/√s.
        dt_s: IMU sample period Δ, s.
    """
    for name, v in (("gyro_white_rad_sqrt_s", gyro_white_rad_sqrt_s),
                    ("process_rad_s_sqrt_s", process_rad_s_sqrt_s)):  # fmt: skip
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {v}")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    q = process_rad_s_sqrt_s**2 * dt_s
    r = gyro_white_rad_sqrt_s**2 / dt_s
    if r == 0.0:
        return 1.0
    if q == 0.0:
        raise ValueError("process noise 0 with a noisy gyro: the steady gain is 0 (no filter)")
    p_pred = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r))
    return p_pred / (p_pred + r)


def filtered_rates(gyro: Tensor, torque: Tensor, inertia_kgm2: Tensor, gain: float,
                   dt_s: float) -> Tensor:  # fmt: skip
    """Filtered rates ``ẑ_s`` (F, n, 3) of gyro samples (F, n, 3), rad/s; no gradient.

    Args:
        gyro: raw (or corrected) gyro samples per flight, rad/s.
        torque: (F, n, 3) body torque acting between sample ``s−1`` and ``s``, N·m.
        inertia_kgm2: (3, 3) inertia of the prediction, kg·m².
        gain: κ (:func:`steady_gain`); 1 returns the samples themselves.
        dt_s: IMU sample period, s.
    """
    if gyro.shape != torque.shape or gyro.ndim != 3 or gyro.shape[-1] != 3:
        raise ValueError(f"gyro and torque must be (F, n, 3), got {gyro.shape}, {torque.shape}")
    with torch.no_grad():
        J = inertia_kgm2.detach().to(torch.float64)
        y = gyro.detach().to(torch.float64)
        prev = torch.cat((y[:, :1], y[:, :-1]), 1)
        gyroscopic = torch.cross(prev, prev @ J.T, dim=-1)
        accel = (torque.detach().to(torch.float64) - gyroscopic) @ torch.linalg.inv(J).T
        drive = (1.0 - gain) * accel * dt_s + gain * y
        drive[:, 0] = y[:, 0]  # ẑ_0 = y_0
        z = lfilter([1.0], [1.0, -(1.0 - gain)], drive.numpy(), axis=1)
    return torch.from_numpy(np.ascontiguousarray(z)).to(gyro.dtype)


__all__ = ["filtered_rates", "steady_gain"]
