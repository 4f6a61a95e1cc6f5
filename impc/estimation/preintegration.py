r"""Differentiable IMU pre-integration on SO(3) between two control steps (Forster et al.).

Given the (corrected) samples ``(ω_i, f_i)``, ``i = 0..n-1`` of one control period (gyro
rad/s, specific force m/s², body FLU, each held over ``dt_i``), the increments expressed in
the body frame at the start of the period are

.. math::
    \Delta R_{i+1} &= \Delta R_i \operatorname{Exp}(\omega_i\,dt_i), \qquad \Delta R_0 = I \\
    \Delta v_{i+1} &= \Delta v_i + \Delta R_i f_i\,dt_i \\
    \Delta p_{i+1} &= \Delta p_i + \Delta v_i\,dt_i + \tfrac12 \Delta R_i f_i\,dt_i^2

and the state propagates from ``(R_k, v_k, p_k)`` in W (ENU, ``g_W = (0, 0, −g0)``) as

.. math::
    R_{k+1} = R_k \Delta R, \quad v_{k+1} = v_k + g_W \Delta t + R_k \Delta v, \quad
    p_{k+1} = p_k + v_k \Delta t + \tfrac12 g_W \Delta t^2 + R_k \Delta p .

This is the same zero-order-hold scheme as :mod:`impc.estimation.strapdown` (specific force
rotated by the attitude at the start of each sample), regrouped so that the increments do not
depend on the start state: the denoiser's corrections reach ``x^I_{k+1}`` through them.
``pypose.module.IMUPreintegrator`` computes the same ``ΔR, Δv, Δp`` when its gravity is
zero; with gravity it folds ``−R_i^{-1} g`` into every sample, which equals the form above
when it is given the start-of-sample rotations (``rot=``); by default it uses the rotation at
the *end* of each sample, an ``O(|ω| g dt²)`` difference per sample.

The 12-state (DESIGN §2) after the step has ``ω_B`` = the last gyro sample of the period:
with the logs' timing (IMU samples at the end of their period) that sample is the rate at the
control instant ``k+1``. Batched over leading dimensions, any float dtype, differentiable.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.dynamics.rotation import euler_to_matrix, matrix_to_euler, so3_exp
from impc.dynamics.state import EULER, GRAVITY_M_S2, OMEGA, POS, VEL


class Preintegrated(NamedTuple):
    """Increments of one period, in the body frame at its start.

    Attributes:
        delta_R: (..., 3, 3) rotation increment ΔR.
        delta_v: (..., 3) velocity increment Δv (gravity-free), m/s.
        delta_p: (..., 3) position increment Δp (gravity-free), m.
        delta_t: (...) duration Δt, s.
        last_gyro: (..., 3) the period's last gyro sample, rad/s (the rate at its end).
    """

    delta_R: Tensor  # noqa: N815 (R: rotation matrix, as in the maths)
    delta_v: Tensor
    delta_p: Tensor
    delta_t: Tensor
    last_gyro: Tensor


def _dt(dt_s: float | Tensor, like: Tensor) -> Tensor:
    """Sample periods as (..., n, 1) (or (1, 1)) on the dtype/device of ``like``."""
    if isinstance(dt_s, Tensor):
        return dt_s.to(dtype=like.dtype, device=like.device).unsqueeze(-1)
    return torch.full((1, 1), float(dt_s), dtype=like.dtype, device=like.device)


def preintegrate(gyro: Tensor, accel: Tensor, dt_s: float | Tensor) -> Preintegrated:
    """Pre-integrate the samples of one period (see the module docstring).

    Args:
        gyro: (..., n, 3) body rates, rad/s.
        accel: (..., n, 3) specific forces in B, m/s².
        dt_s: sample period, s: a float or a tensor broadcastable to (..., n).

    Returns:
        The :class:`Preintegrated` increments.
    """
    # gyro, accel: (..., n, 3); dt: (..., n, 1)
    if gyro.shape != accel.shape or gyro.ndim < 2 or gyro.shape[-1] != 3:
        raise ValueError(f"gyro/accel: expected equal shapes (..., n, 3), got {gyro.shape}")
    n = gyro.shape[-2]
    dt = _dt(dt_s, gyro).expand(*gyro.shape[:-1], 1)
    step_R = so3_exp(gyro * dt)  # (..., n, 3, 3)
    eye = torch.eye(3, dtype=gyro.dtype, device=gyro.device).expand(*gyro.shape[:-2], 3, 3)
    Rs = [eye]
    for i in range(n - 1):
        Rs.append(Rs[-1] @ step_R[..., i, :, :])
    R_start = torch.stack(Rs, -3)  # (..., n, 3, 3): ΔR_i, rotation at the start of sample i
    a = (R_start @ accel.unsqueeze(-1)).squeeze(-1)  # (..., n, 3)
    dv_i = a * dt
    v_before = torch.cumsum(dv_i, -2) - dv_i  # Δv_i, (..., n, 3)
    delta_p = (v_before * dt + 0.5 * a * dt * dt).sum(-2)
    return Preintegrated(
        delta_R=R_start[..., -1, :, :] @ step_R[..., -1, :, :],
        delta_v=dv_i.sum(-2),
        delta_p=delta_p,
        delta_t=dt.squeeze(-1).sum(-1),
        last_gyro=gyro[..., -1, :],
    )


def propagate(
    R_wb: Tensor,
    v_w: Tensor,
    p_w: Tensor,
    pre: Preintegrated,
    *,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> tuple[Tensor, Tensor, Tensor]:
    """Apply increments to a start state: ``(R_{k+1}, v_{k+1}, p_{k+1})``.

    Args:
        R_wb: (..., 3, 3) attitude body->world at the start.
        v_w: (..., 3) velocity in W, m/s.
        p_w: (..., 3) position in W, m.
        pre: increments of the period (batch shape broadcastable to the state's).
        gravity_m_s2: magnitude of gravity g0, m/s².

    Returns:
        Attitude (..., 3, 3), velocity (..., 3) m/s and position (..., 3) m at the end.
    """
    # R_wb: (..., 3, 3); v_w, p_w: (..., 3)
    g_w = torch.tensor((0.0, 0.0, -gravity_m_s2), dtype=v_w.dtype, device=v_w.device)
    dt = pre.delta_t.unsqueeze(-1)
    R_next = R_wb @ pre.delta_R
    v_next = v_w + g_w * dt + (R_wb @ pre.delta_v.unsqueeze(-1)).squeeze(-1)
    p_next = p_w + v_w * dt + 0.5 * g_w * dt * dt + (R_wb @ pre.delta_p.unsqueeze(-1)).squeeze(-1)
    return R_next, v_next, p_next


def propagate_state(x: Tensor, pre: Preintegrated, *, gravity_m_s2: float = GRAVITY_M_S2) -> Tensor:
    """Next 12-state ``x^I_{k+1}`` from ``x^I_k`` and the period's increments.

    Args:
        x: (..., 12) state ``[r_W, (φ, θ, ψ), v_W, ω_B]`` at control step k.
        pre: increments of period k.
        gravity_m_s2: magnitude of gravity g0, m/s².

    Returns:
        (..., 12) state at step k+1; ``ω_B`` is ``pre.last_gyro``.
    """
    # x: (..., 12) -> (..., 12)
    R = euler_to_matrix(x[..., EULER])
    R1, v1, p1 = propagate(R, x[..., VEL], x[..., POS], pre, gravity_m_s2=gravity_m_s2)
    out = torch.empty_like(x)
    out[..., POS], out[..., EULER], out[..., VEL] = p1, matrix_to_euler(R1), v1
    out[..., OMEGA] = pre.last_gyro.to(x.dtype)
    return out


def step_states(x: Tensor, gyro: Tensor, accel: Tensor, dt_s: float | Tensor) -> Tensor:
    """One-step pre-integrated states for many periods at once (batched convenience).

    Args:
        x: (..., 12) start states, one per period.
        gyro: (..., n, 3) the period's gyro samples, rad/s.
        accel: (..., n, 3) the period's specific forces, m/s².
        dt_s: sample period, s.

    Returns:
        (..., 12) the states at the ends of the periods.
    """
    # x: (..., 12); gyro, accel: (..., n, 3)
    return propagate_state(x, preintegrate(gyro, accel, dt_s))


def rotation_error(R_a: Tensor, R_b: Tensor) -> Tensor:
    """Geodesic rotation vector ``Log(R_bᵀ R_a)`` (..., 3), rad, differentiable near 0.

    Uses the first-order form ``vee(½(E − Eᵀ))`` with ``E = R_bᵀ R_a``: exact to O(|e|³) and
    smooth at the identity (where the exact log has a removable singularity in autograd).
    """
    # R_a, R_b: (..., 3, 3) -> (..., 3)
    E = R_b.transpose(-1, -2) @ R_a
    S = 0.5 * (E - E.transpose(-1, -2))
    return torch.stack((S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]), -1)


__all__ = [
    "Preintegrated",
    "preintegrate",
    "propagate",
    "propagate_state",
    "rotation_error",
    "step_states",
]
