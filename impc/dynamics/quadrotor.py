r"""The 12-state Newton–Euler quadrotor model the MPC plans with (paper eq. (dyn)).

.. math::
    m \ddot r = -m g z_W + T z_B, \qquad J \dot\omega = -\omega \times J\omega + \tau,

with 3-2-1 Euler kinematics :math:`\dot\Theta = W(\Theta)\,\omega_B`. State and input
layout: :mod:`impc.dynamics.state`. Everything is batched over leading dimensions, works in
float32 and float64 and is differentiable with respect to state, input, mass and inertia.

This is the physics reference (the simulator's and the training objective's model). The
MPC plans with :mod:`impc.control.model`, the same mathematics with J⁻¹ computed once and
analytic RK4 Jacobians; tests hold that model to this one (values to 1e-12, Jacobians to
``torch.func.jacrev`` of :func:`rk4_step`), and the numba kernels to that model.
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
    if inertia_kgm2.ndim == 2:  # one inertia for every state: invert the 3x3 once
        w_dot = rhs @ torch.linalg.inv(inertia_kgm2).mT
    else:
        J = inertia_kgm2.expand(*rhs.shape[:-1], 3, 3)
        w_dot = torch.linalg.solve(J, rhs.unsqueeze(-1)).squeeze(-1)
    return torch.cat((v, euler_dot, acc, w_dot), -1)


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


__all__ = ["dynamics", "rk4_step"]
