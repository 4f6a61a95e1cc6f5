r"""Upper-level objectives: replay and bi-level (DESIGN §5), plus the AirIMU supervision.

For each logged control step k the IMU gives ``x^I_{k+1} = P(x^I_k, ĩ_k)`` (pre-integration
of the period's corrected samples ``ĩ_k`` from the *detached* ``x^I_k``), the model gives a
prediction ``x_{k+1}``:

* **replay**: ``x_{k+1} = F_{RK4,θ}(x^I_k, u_k)`` with the *logged* applied control ``u_k``
  (exact for any log, real ones included);
* **bilevel**: ``x_{k+1} = x_1`` of the d-MPC re-solved from ``x^I_k`` with the current
  ``θ = (m, J)``; gradients reach ``θ`` through the MPC's implicit derivative (and through
  its model), the network through ``x^I_{k+1}``. Exact only on-policy (logs flown with ``θ``).

The per-step loss is ``U_k = Σ_j ρ(w_j ‖e_j‖)`` over the terms ``j`` ∈ {attitude (rad,
``Log(R_predᵀ R^I)``), rate (rad/s), velocity (m/s), position (m)}, with ``w_j`` the inverse
of each term's scale and ``ρ`` the identity (the paper's norm), the square, or Huber (robust
to steps with unmodelled wind torques, which real logs cannot flag).
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.control.mpc import MPC
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.rotation import euler_to_matrix, matrix_to_euler
from impc.dynamics.state import EULER, GRAVITY_M_S2, OMEGA, POS, VEL
from impc.estimation.preintegration import preintegrate, propagate_state, rotation_error
from impc.estimation.strapdown import integrate
from impc.imperative.config import BilevelGradient, LossConfig, Robust
from impc.imperative.dataset import StepData
from impc.imperative.replay_numba import replay_step, supports


def residuals(x_meas: Tensor, x_pred: Tensor, R_meas: Tensor | None = None) -> dict[str, Tensor]:
    """The per-term residuals (S, 3) between ``x^I_{k+1}`` and the prediction (S, 12).

    ``R_meas``: the attitude (S, 3, 3) of ``x_meas`` if already at hand (a fixed target)."""
    # x_meas, x_pred: (S, 12)
    R_m = euler_to_matrix(x_meas[..., EULER]) if R_meas is None else R_meas
    R_p = euler_to_matrix(x_pred[..., EULER])
    return {
        "attitude": rotation_error(R_m, R_p),
        "rate": x_meas[..., OMEGA] - x_pred[..., OMEGA],
        "velocity": x_meas[..., VEL] - x_pred[..., VEL],
        "position": x_meas[..., POS] - x_pred[..., POS],
    }


def robust(r: Tensor, kind: Robust, delta: float) -> Tensor:
    """ρ(r) for non-negative ``r``: ``r``, ``r²``, Huber (``r²/2`` then linear) or Cauchy.

    Cauchy, ``½δ² log(1 + r²/δ²)``, is redescending: a step whose residual is many δ (a gust
    torque the model lacks) pulls with a force that falls as ``1/r``.
    """
    if kind == "l2":
        return r
    if kind == "squared":
        return r * r
    if kind == "cauchy":
        return 0.5 * delta * delta * torch.log1p((r / delta) ** 2)
    return torch.where(r <= delta, 0.5 * r * r, delta * (r - 0.5 * delta))


def _norm(e: Tensor) -> Tensor:
    """‖e‖ over the last axis with a finite gradient at 0."""
    return torch.sqrt((e * e).sum(-1) + 1e-24)


def step_loss(
    x_meas: Tensor, x_pred: Tensor, cfg: LossConfig, R_meas: Tensor | None = None
) -> Tensor:
    """Per-step upper-level loss ``U_k`` (S,) (module docstring); ``R_meas`` as in
    :func:`residuals`."""
    # x_meas, x_pred: (S, 12) -> (S,)
    res = residuals(x_meas, x_pred, R_meas)
    w = {
        "attitude": cfg.attitude_weight, "rate": cfg.rate_weight,
        "velocity": cfg.velocity_weight, "position": cfg.position_weight,
    }  # fmt: skip
    total = x_meas.new_zeros(x_meas.shape[:-1])
    for name, e in res.items():
        if w[name] > 0:
            total = total + robust(w[name] * _norm(e), cfg.robust, cfg.huber_delta)
    return total


def imu_states(data: StepData, imu: Tensor) -> Tensor:
    """``x^I_k`` (S, 12) from integrating ``imu`` (F, n_max, 6) through each whole flight.

    Each flight starts from its logged estimate at its first step (the true initial state in
    simulation) and integrates every sample from that step's period on (strapdown scheme, no
    gradient). ``ω_B`` is the sample before each period (the logged estimate's at a start).
    """
    # imu: (F, n_max, 6) -> (S, 12)
    with torch.no_grad():
        F, n_max = imu.shape[:2]
        first = torch.full((F,), data.n_steps, dtype=torch.long)
        first = first.scatter_reduce(0, data.flight, torch.arange(data.n_steps), "amin")
        first = first.clamp(max=data.n_steps - 1)
        start = data.sample_index[first, 0]  # (F,)
        idx = (start[:, None] + torch.arange(n_max)).clamp(max=n_max - 1)
        shifted = imu.gather(1, idx[..., None].expand(F, n_max, 6))
        x0 = data.estimate[first]  # (F, 12)
        R, v, p = integrate(
            shifted[..., :3], shifted[..., 3:], data.dt_imu_s,
            euler_to_matrix(x0[:, EULER]), x0[:, VEL], x0[:, POS],
        )  # fmt: skip
        j = data.sample_index[:, 0] - start[data.flight]  # (S,)
        f = data.flight
        x = torch.empty(data.n_steps, 12, dtype=imu.dtype)
        x[:, POS], x[:, VEL] = p[f, j], v[f, j]
        x[:, EULER] = matrix_to_euler(R[f, j])
        prev = (data.sample_index[:, 0] - 1).clamp(min=0)
        omega = imu[f, prev, :3]
        x[:, OMEGA] = torch.where((j == 0)[:, None], data.estimate[:, OMEGA], omega)
    return x


def imu_next(data: StepData, x_k: Tensor, imu: Tensor) -> Tensor:
    """``x^I_{k+1}`` (S, 12): pre-integrate each period of ``imu`` (F, n_max, 6) from ``x_k``.

    Gradients reach ``imu`` through the pre-integrated attitude, velocity and position; the
    rate ``ω_{k+1}`` (the last corrected gyro sample) is detached: a network free to shape
    the rate samples the rate term compares against ``J⁻¹τ`` could absorb any inertia error
    (observed: the joint fit diverges), while the increments stay anchored by integration.
    """
    win = data.window(imu)  # (S, n, 6)
    pre = preintegrate(win[..., :3], win[..., 3:], data.dt_imu_s)
    return propagate_state(x_k.detach(), pre._replace(last_gyro=pre.last_gyro.detach()))


def replay_prediction(x_k: Tensor, u_k: Tensor, params: RigidBodyParams, dt_s: float) -> Tensor:
    """``F_RK4,θ(x^I_k, u_k)`` (S, 12) under the logged control ``u_k`` (S, 4)."""
    m, J = params()
    x = x_k.detach()
    if supports(x, u_k, m, J):  # float64 on the CPU: the numba kernels (same mathematics)
        return replay_step(x, u_k, m, J, dt_s)
    return rk4_step(x, u_k, m, J, dt_s)


def bilevel_prediction(
    x_k: Tensor,
    params: RigidBodyParams,
    mpc: MPC,
    gradient: BilevelGradient = "implicit",
    x_start: Tensor | None = None,
) -> Tensor:
    """``x_1`` (S, 12) of the d-MPC re-solved from the detached ``x^I_k`` with ``θ``.

    The MPC is solved from ``x_k`` (what the controller saw); the model's step under the
    re-solved action starts from ``x_start`` (default ``x_k``; the Kalman start rate of
    :mod:`impc.imperative.start_rate`).

    ``gradient``: ``implicit`` differentiates the lower level exactly,
    ``dx_1/dθ = ∂F/∂θ + ∂F/∂u · du*/dθ``; ``first_order`` drops ``du*/dθ`` (the action is
    re-solved with the current ``θ`` but held fixed in the backward pass: the limit of the
    paper's one-step PyPose gradient, whose Jacobians are detached). The exact term nearly
    cancels ``∂F/∂m`` (the MPC's thrust reference is ``m g``: what the model predicts after
    its own re-solved action barely depends on ``m``), so only ``first_order`` sees the mass.
    """
    m, J = params()
    start = x_k if x_start is None else x_start
    if gradient == "first_order":
        with torch.no_grad():
            u0 = mpc(x_k.detach(), m.detach(), J.detach()).u[:, 0]
        return rk4_step(start.detach(), u0, m, J, mpc.config.dt_s)
    sol = mpc(x_k.detach(), m, J)
    if x_start is None:
        x1: Tensor = sol.x[:, 1]
        return x1
    return rk4_step(x_start.detach(), sol.u[:, 0], m, J, mpc.config.dt_s)


def supervised_loss(
    data: StepData, imu: Tensor, cfg: LossConfig, gravity_m_s2: float = GRAVITY_M_S2
) -> Tensor:
    """AirIMU-style supervision (S,): attitude and velocity increments of each period vs truth.

    ``e_R = Log((R_kᵀR_{k+1})ᵀ ΔR)``, ``e_v = R_k Δv + g_W Δt − (v_{k+1} − v_k)`` with the
    true ``R_k``, ``v``; weights of ``cfg`` (attitude, velocity), ``ρ`` =
    ``cfg.supervised_robust`` (measured on 12 MPC-flown flights, held-out attitude RMSE vs
    classic: squared 0.83, Huber 0.85, Cauchy 1.26: Cauchy fits the per-flight bias of the
    quiet steps and ignores the high-rate ones whose discretisation error generalises).
    """
    return supervised_window_loss(data, data.window(imu), cfg, gravity_m_s2)


def supervised_window_loss(
    data: StepData, win: Tensor, cfg: LossConfig, gravity_m_s2: float = GRAVITY_M_S2
) -> Tensor:
    """:func:`supervised_loss` (S,) of the period samples ``win`` (S, n, 6) of ``data``'s steps
    (``data.window(imu)``, or the network run on those periods alone)."""
    if data.truth is None or data.truth_next is None:
        raise ValueError("supervised_loss needs ground truth")
    assert data.truth_R is not None
    assert data.truth_R_next is not None
    pre = preintegrate(win[..., :3], win[..., 3:], data.dt_imu_s)
    dR_true = data.truth_R.transpose(-1, -2) @ data.truth_R_next
    e_R = rotation_error(pre.delta_R, dR_true)
    g_w = torch.tensor((0.0, 0.0, -gravity_m_s2), dtype=win.dtype)
    dv = (data.truth_R @ pre.delta_v.unsqueeze(-1)).squeeze(-1) + g_w * pre.delta_t[:, None]
    e_v = dv - (data.truth_next[:, VEL] - data.truth[:, VEL])
    rho, delta = cfg.supervised_robust, cfg.huber_delta
    return robust(cfg.attitude_weight * _norm(e_R), rho, delta) + robust(
        cfg.velocity_weight * _norm(e_v), rho, delta
    )


__all__ = [
    "BilevelGradient",
    "LossConfig",
    "bilevel_prediction",
    "imu_next",
    "imu_states",
    "replay_prediction",
    "residuals",
    "robust",
    "step_loss",
    "supervised_loss",
    "supervised_window_loss",
]
