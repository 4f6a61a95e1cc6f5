r"""The 12-state Newton–Euler quadrotor model the MPC plans with (paper eq. (dyn)).

.. math::
    m \ddot r = -m g z_W + T z_B, \qquad J \dot\omega = -\omega \times J\omega + \tau,

with 3-2-1 Euler kinematics :math:`\dot\Theta = W(\Theta)\,\omega_B`. State and input
layout: :mod:`impc.dynamics.state`. Everything is batched over leading dimensions, works in
float32 and float64 and is differentiable with respect to state, input, mass and inertia.

The analytic Jacobians :func:`jacobians` and :func:`rk4_jacobians` are what the MPC uses;
tests hold them against ``torch.func.jacrev`` to 1e-8 in float64.
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.dynamics.state import GRAVITY_M_S2


def _trig(euler: Tensor) -> tuple[Tensor, ...]:
    phi, theta, psi = euler.unbind(-1)
    return (
        torch.cos(phi), torch.sin(phi), torch.cos(theta), torch.sin(theta),
        torch.cos(psi), torch.sin(psi),
    )  # fmt: skip


def dynamics(
    x: Tensor, u: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor, g_m_s2: float = GRAVITY_M_S2
) -> Tensor:
    """Continuous-time state derivative ``ẋ = f(x, u; m, J)``.

    Args:
        x: (..., 12) state [r_W, Θ, v_W, ω_B].
        u: (..., 4) input [T (N), τ_B (N·m)].
        mass_kg: (...) or scalar mass, kg.
        inertia_kgm2: (..., 3, 3) or (3, 3) inertia, kg·m².
        g_m_s2: gravitational acceleration, m/s².

    Returns:
        (..., 12) time derivative of ``x``.
    """
    cf, sf, ct, st, cp, sp = _trig(x[..., 3:6])
    v = x[..., 6:9]
    w = x[..., 9:12]
    p, q, r = w.unbind(-1)
    tt = st / ct
    euler_dot = torch.stack(
        (p + (sf * q + cf * r) * tt, cf * q - sf * r, (sf * q + cf * r) / ct), -1
    )
    a_t = u[..., 0] / mass_kg  # thrust acceleration along z_B, m/s²
    z_b = torch.stack((cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf), -1)
    acc = a_t.unsqueeze(-1) * z_b
    acc = acc - torch.tensor([0.0, 0.0, g_m_s2], dtype=x.dtype, device=x.device)
    Jw = (inertia_kgm2 @ w.unsqueeze(-1)).squeeze(-1)
    rhs = u[..., 1:4] - torch.linalg.cross(w, Jw)
    w_dot = torch.linalg.solve(inertia_kgm2.expand(*rhs.shape[:-1], 3, 3), rhs.unsqueeze(-1))
    return torch.cat((v, euler_dot, acc, w_dot.squeeze(-1)), -1)


def jacobians(
    x: Tensor, u: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor, g_m_s2: float = GRAVITY_M_S2
) -> tuple[Tensor, Tensor, Tensor]:
    """Value and analytic Jacobians of :func:`dynamics`.

    Returns:
        ``(f, A, B)`` with f (..., 12), A = ∂f/∂x (..., 12, 12), B = ∂f/∂u (..., 12, 4).
    """
    # x: (..., 12), u: (..., 4)
    f = dynamics(x, u, mass_kg, inertia_kgm2, g_m_s2)
    batch = x.shape[:-1]
    cf, sf, ct, st, cp, sp = _trig(x[..., 3:6])
    w = x[..., 9:12]
    _p, q, r = w.unbind(-1)
    A = x.new_zeros(*batch, 12, 12)
    B = x.new_zeros(*batch, 12, 4)
    eye3 = torch.eye(3, dtype=x.dtype, device=x.device)
    A[..., 0:3, 6:9] = eye3
    # Euler kinematics: rows 3..5, w.r.t. φ (3), θ (4) and ω (9..11).
    tt = st / ct
    sec2 = 1.0 / (ct * ct)
    a = sf * q + cf * r  # appears in φ̇ and ψ̇
    da_dphi = cf * q - sf * r
    A[..., 3, 3] = da_dphi * tt
    A[..., 3, 4] = a * sec2
    A[..., 3, 9] = 1.0
    A[..., 3, 10] = sf * tt
    A[..., 3, 11] = cf * tt
    A[..., 4, 3] = -sf * q - cf * r
    A[..., 4, 10] = cf
    A[..., 4, 11] = -sf
    A[..., 5, 3] = da_dphi / ct
    A[..., 5, 4] = a * st * sec2
    A[..., 5, 10] = sf / ct
    A[..., 5, 11] = cf / ct
    # Translational: acc = (T/m) z_B(Θ) - g e3.
    a_t = (u[..., 0] / mass_kg).expand(batch)
    z_b = torch.stack((cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf), -1)
    dz_dphi = torch.stack((-cp * st * sf + sp * cf, -sp * st * sf - cp * cf, -ct * sf), -1)
    dz_dtheta = torch.stack((cp * ct * cf, sp * ct * cf, -st * cf), -1)
    dz_dpsi = torch.stack(
        (-sp * st * cf + cp * sf, cp * st * cf + sp * sf, torch.zeros_like(ct)), -1
    )
    A[..., 6:9, 3] = a_t.unsqueeze(-1) * dz_dphi
    A[..., 6:9, 4] = a_t.unsqueeze(-1) * dz_dtheta
    A[..., 6:9, 5] = a_t.unsqueeze(-1) * dz_dpsi
    m = torch.as_tensor(mass_kg, dtype=x.dtype, device=x.device)
    B[..., 6:9, 0] = z_b / m.unsqueeze(-1)
    # Rotational: ω̇ = J⁻¹ (τ − ω × Jω);  ∂/∂ω = J⁻¹ (hat(Jω) − hat(ω) J).
    J = inertia_kgm2.expand(*batch, 3, 3)
    Jinv = torch.linalg.inv(J)
    Jw = (J @ w.unsqueeze(-1)).squeeze(-1)
    d_cross = _hat(Jw) - _hat(w) @ J
    A[..., 9:12, 9:12] = Jinv @ d_cross
    B[..., 9:12, 1:4] = Jinv
    return f, A, B


def _hat(v: Tensor) -> Tensor:
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack(
        (torch.stack((o, -z, y), -1), torch.stack((z, o, -x), -1), torch.stack((-y, x, o), -1)),
        -2,
    )


def rk4_step(
    x: Tensor,
    u: Tensor,
    mass_kg: Tensor,
    inertia_kgm2: Tensor,
    dt_s: float,
    g_m_s2: float = GRAVITY_M_S2,
) -> Tensor:
    """One classical Runge–Kutta 4 step of :func:`dynamics` with ``u`` held over ``dt_s``."""
    k1 = dynamics(x, u, mass_kg, inertia_kgm2, g_m_s2)
    k2 = dynamics(x + 0.5 * dt_s * k1, u, mass_kg, inertia_kgm2, g_m_s2)
    k3 = dynamics(x + 0.5 * dt_s * k2, u, mass_kg, inertia_kgm2, g_m_s2)
    k4 = dynamics(x + dt_s * k3, u, mass_kg, inertia_kgm2, g_m_s2)
    return x + (dt_s / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_jacobians(
    x: Tensor,
    u: Tensor,
    mass_kg: Tensor,
    inertia_kgm2: Tensor,
    dt_s: float,
    g_m_s2: float = GRAVITY_M_S2,
) -> tuple[Tensor, Tensor, Tensor]:
    """Next state of :func:`rk4_step` and its analytic Jacobians by the chain rule.

    Returns:
        ``(x_next, F_x, F_u)`` with x_next (..., 12), F_x (..., 12, 12), F_u (..., 12, 4).
    """
    h = dt_s
    eye = torch.eye(12, dtype=x.dtype, device=x.device)
    k1, A1, B1 = jacobians(x, u, mass_kg, inertia_kgm2, g_m_s2)
    k2, A2, B2 = jacobians(x + 0.5 * h * k1, u, mass_kg, inertia_kgm2, g_m_s2)
    k3, A3, B3 = jacobians(x + 0.5 * h * k2, u, mass_kg, inertia_kgm2, g_m_s2)
    k4, A4, B4 = jacobians(x + h * k3, u, mass_kg, inertia_kgm2, g_m_s2)
    dk1x, dk1u = A1, B1
    dk2x = A2 @ (eye + 0.5 * h * dk1x)
    dk2u = A2 @ (0.5 * h * dk1u) + B2
    dk3x = A3 @ (eye + 0.5 * h * dk2x)
    dk3u = A3 @ (0.5 * h * dk2u) + B3
    dk4x = A4 @ (eye + h * dk3x)
    dk4u = A4 @ (h * dk3u) + B4
    x_next = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    Fx = eye + (h / 6.0) * (dk1x + 2 * dk2x + 2 * dk3x + dk4x)
    Fu = (h / 6.0) * (dk1u + 2 * dk2u + 2 * dk3u + dk4u)
    return x_next, Fx, Fu


__all__ = ["dynamics", "jacobians", "rk4_jacobians", "rk4_step"]
