r"""Control-effectiveness gains from a real log whose ``/control`` is normalised (PX4 setpoints).

A real PX4 log's ``/control`` holds thrust and torque *setpoints* in [−1, 1] whose physical
scales (N, N·m) are unknown (the ingest metadata says so), so mass and inertia cannot be
learned separately from it; what the log does determine is the *effectiveness*:

.. math::
    \bar f_{z,k} = g_T\,u_{T,k-d} + c_T, \qquad
    \bar\omega_{k+1} = \bar\omega_k + (a_\tau \odot u_{\tau,k-d} + b_\tau \odot
    u_{\tau,k+1-d} + c_\tau)\,\Delta t_k, \qquad g_\tau = a_\tau + b_\tau,

with ``ū_k`` the period means of the IMU samples in ``[t_k, t_{k+1})`` (specific force
along body z, m/s², and body rate, rad/s), ``g_T`` (m/s² per unit thrust), ``g_τ``
(rad/s² per unit torque, per axis), offsets ``c`` (trim, hover bias) and ``d`` a control
delay in control steps. The difference of two period means spans both periods' controls
(for n samples per period, weights ``(n−1)/2n`` and ``(n+1)/2n`` of a constant
acceleration), hence the two taps ``a, b`` whose sum is the gain. Both models are linear in
their coefficients: :func:`fit_gains` solves them by least squares on the first
``1 − holdout_fraction`` of the steps (deterministic, closed
form); :func:`one_step_errors` gives the one-step prediction RMSE of ``ω̄`` and ``f̄_z`` on
the held-out last part. The gyroscopic term ``ω × Jω`` is neglected (J unknown; it is
second order at the rates of a stabilised flight).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from impc.arrays import F64
from impc.errors import LogError
from impc.io.flight import FlightLog
from impc.io.schema import TOPIC_CONTROL
from impc.reallog.config import EffectivenessConfig


@dataclass(frozen=True)
class EffectivenessSteps:
    """Per control period k: duration, normalised control and the IMU period means.

    Attributes:
        dt_s: (S,) control period Δt_k, s.
        u: (S, 4) normalised [thrust, τx, τy, τz] applied over the period.
        omega: (S, 3) mean body rate over the period, rad/s.
        accel: (S, 3) mean specific force over the period, m/s².
    """

    dt_s: F64
    u: F64
    omega: F64
    accel: F64

    @property
    def n(self) -> int:
        """Number of periods S."""
        return int(self.dt_s.shape[0])


@dataclass(frozen=True)
class Gains:
    """``g_T`` (m/s²/unit), ``c_T`` (m/s²), taps ``(a_τ, b_τ)`` (3, 2) rad/s²/unit, ``c_τ``."""

    thrust: float
    thrust_offset: float
    torque_taps: F64
    torque_offset: F64

    @property
    def torque(self) -> F64:
        """``g_τ = a_τ + b_τ`` (3,), rad/s² per unit."""
        out: F64 = self.torque_taps.sum(-1)
        return out


def steps_from_arrays(
    t_imu_ns: npt.NDArray[np.int64],
    gyro: F64,
    accel: F64,
    t_ctrl_ns: npt.NDArray[np.int64],
    u: F64,
) -> EffectivenessSteps:
    """Period means of the IMU for each control period with at least one sample."""
    i0 = np.searchsorted(t_imu_ns, t_ctrl_ns[:-1], side="left")
    i1 = np.searchsorted(t_imu_ns, t_ctrl_ns[1:], side="left")
    ok = i1 > i0
    cs_g = np.concatenate((np.zeros((1, 3)), np.cumsum(gyro, 0)), 0)
    cs_a = np.concatenate((np.zeros((1, 3)), np.cumsum(accel, 0)), 0)
    cnt = np.maximum(i1 - i0, 1)[:, None]
    return EffectivenessSteps(
        dt_s=(np.diff(t_ctrl_ns) * 1e-9)[ok],
        u=u[:-1][ok],
        omega=((cs_g[i1] - cs_g[i0]) / cnt)[ok],
        accel=((cs_a[i1] - cs_a[i0]) / cnt)[ok],
    )


def steps_from_log(flight: FlightLog) -> EffectivenessSteps:
    """:func:`steps_from_arrays` of a log: ``/control`` force z and torque as ``u``.

    Raises:
        LogError: no ``/control``, or fewer than 10 usable periods.
    """
    if flight.control is None:
        raise LogError(f"no {TOPIC_CONTROL} topic: the effectiveness fit needs the control")
    c = flight.control
    u = np.concatenate((c.force_n[:, 2:3], c.torque_nm), -1)
    s = steps_from_arrays(flight.imu.t_ns, flight.imu.gyro_rad_s, flight.imu.accel_m_s2,
                          c.t_ns, u)  # fmt: skip
    if s.n < 10:
        raise LogError(f"only {s.n} control periods with IMU samples: too few to fit")
    return s


def _design(steps: EffectivenessSteps, d: int) -> tuple[F64, F64, F64, F64]:
    """Delayed controls u_{k-d}, u_{k+1-d}, rate change / Δt, specific force z, aligned."""
    # pairs (k, k+1) with controls u_{k-d}, u_{k+1-d}: k = d .. S-2
    k = np.arange(d, steps.n - 1)
    alpha = (steps.omega[k + 1] - steps.omega[k]) / steps.dt_s[k, None]
    return steps.u[k - d], steps.u[k + 1 - d], alpha, steps.accel[k, 2]


def split_index(n: int, holdout_fraction: float) -> int:
    """First held-out index of ``n`` pairs (the last ``holdout_fraction`` are held out)."""
    return max(1, min(n - 1, round(n * (1.0 - holdout_fraction))))


def fit_gains(steps: EffectivenessSteps, cfg: EffectivenessConfig) -> Gains:
    """Least-squares gains and offsets on the training part (see the module docstring)."""
    u, u1, alpha, fz = _design(steps, cfg.delay_steps)
    n = split_index(len(fz), cfg.holdout_fraction)
    ones = np.ones(n)
    if cfg.thrust_offset:
        A = np.stack((u[:n, 0], ones), -1)
        (gT, cT), *_ = np.linalg.lstsq(A, fz[:n], rcond=None)
    else:
        gT, cT = float(u[:n, 0] @ fz[:n] / (u[:n, 0] @ u[:n, 0])), 0.0
    g, c = np.empty((3, 2)), np.empty(3)
    for a in range(3):
        B = np.stack((u[:n, 1 + a], u1[:n, 1 + a], ones), -1)
        (g[a, 0], g[a, 1], c[a]), *_ = np.linalg.lstsq(B, alpha[:n, a], rcond=None)
    return Gains(float(gT), float(cT), g, c)


def initial_gains(cfg: EffectivenessConfig) -> Gains:
    """The configured initial guess (no offsets; the gain split evenly over the two taps)."""
    taps = np.repeat(np.array(cfg.initial_torque_gain_rad_s2)[:, None] / 2.0, 2, axis=1)
    return Gains(cfg.initial_thrust_gain_m_s2, 0.0, taps, np.zeros(3))


def one_step_errors(
    steps: EffectivenessSteps, gains: Gains, cfg: EffectivenessConfig
) -> dict[str, float]:
    """One-step prediction RMSE on the held-out part: ``ω̄_{k+1}`` (rad/s) and ``f̄_z`` (m/s²)."""
    u, u1, _, fz = _design(steps, cfg.delay_steps)
    n = split_index(len(fz), cfg.holdout_fraction)
    k = np.arange(cfg.delay_steps, steps.n - 1)[n:]
    dt = steps.dt_s[k, None]
    acc = gains.torque_taps[:, 0] * u[n:, 1:] + gains.torque_taps[:, 1] * u1[n:, 1:]
    w_pred = steps.omega[k] + (acc + gains.torque_offset) * dt
    e_w = steps.omega[k + 1] - w_pred
    e_f = fz[n:] - (gains.thrust * u[n:, 0] + gains.thrust_offset)
    return {
        "omega_rmse_rad_s": float(np.sqrt((e_w**2).sum(-1).mean())),
        "specific_force_rmse_m_s2": float(np.sqrt((e_f**2).mean())),
        "heldout_steps": float(len(e_f)),
    }


def fit_report(steps: EffectivenessSteps, cfg: EffectivenessConfig) -> dict[str, object]:
    """Fitted gains, and the held-out one-step errors of the initial guess and of the fit."""
    fitted = fit_gains(steps, cfg)
    return {
        "thrust_gain_m_s2": fitted.thrust,
        "thrust_offset_m_s2": fitted.thrust_offset,
        "torque_gain_rad_s2": fitted.torque.tolist(),
        "torque_taps_rad_s2": fitted.torque_taps.tolist(),
        "torque_offset_rad_s2": fitted.torque_offset.tolist(),
        "heldout_initial": one_step_errors(steps, initial_gains(cfg), cfg),
        "heldout_fitted": one_step_errors(steps, fitted, cfg),
        "config": cfg.model_dump(mode="json"),
    }


__all__ = [
    "EffectivenessConfig",
    "EffectivenessSteps",
    "Gains",
    "fit_gains",
    "fit_report",
    "initial_gains",
    "one_step_errors",
    "split_index",
    "steps_from_arrays",
    "steps_from_log",
]
