r"""RK4 quadrotor model for the solver, with the inverse inertia computed once per solve.

Same mathematics as :mod:`impc.dynamics.quadrotor` (paper eq. (dyn)),

.. math::
    \dot r = v,\quad \dot\Theta = W(\Theta)\,\omega,\quad
    \dot v = \tfrac{T}{m} z_B(\Theta) - g e_3,\quad
    \dot\omega = J^{-1}(\tau - \omega\times J\omega),

discretised with classical RK4, :math:`x_{k+1} = F(x_k, u_k)`. The reference functions solve
with :math:`J` at every call; here :math:`m^{-1}` and :math:`J^{-1}` live in a
:class:`RigidBody` built once per solve, which removes the per-step ``linalg`` calls from the
solver's inner loops. This is the torch reference model of the solver: the numba kernels
(:mod:`impc.control.ilqr.numba_model`) are held to it to 1e-13, and it is held to
:func:`impc.dynamics.quadrotor.rk4_step` (values 1e-12, Jacobians against ``jacrev``).

Parameters broadcast from the right against the batch: with ``inv_mass`` of shape (B,) the
state may be (B, 12), (N, B, 12) or (A, N, B, 12) -- the solver is time-major for this reason.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.control.memo import LastCall
from impc.dynamics.state import GRAVITY_M_S2


class RigidBody(NamedTuple):
    """Model parameters as the solver uses them (all differentiable).

    Attributes:
        inv_mass: (B,) 1/m, 1/kg.
        inertia: (B, 3, 3) J, kg·m².
        inertia_inv: (B, 3, 3) J⁻¹.
        gravity_m_s2: g, m/s².
        dt_s: RK4 step, s.
    """

    inv_mass: Tensor
    inertia: Tensor
    inertia_inv: Tensor
    gravity_m_s2: float
    dt_s: float


_inverse = LastCall(torch.linalg.inv)  # the closed loop's inertia is the same at every call


def make_rigid_body(
    mass_kg: Tensor, inertia_kgm2: Tensor, dt_s: float, gravity_m_s2: float = GRAVITY_M_S2
) -> RigidBody:
    """Build a :class:`RigidBody` from mass (B,) and inertia (B, 3, 3)."""
    # mass_kg: (B,), inertia_kgm2: (B, 3, 3)
    return RigidBody(1.0 / mass_kg, inertia_kgm2, _inverse(inertia_kgm2), gravity_m_s2, dt_s)


def _matvec(M: Tensor, v: Tensor) -> Tensor:
    # M: (B, 3, 3), v: (..., B, 3) -> (..., B, 3)
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def derivative(x: Tensor, u: Tensor, body: RigidBody) -> Tensor:
    """Continuous-time ``ẋ = f(x, u)``: x (..., B, 12), u (..., B, 4) -> (..., B, 12)."""
    # x: (..., B, 12), u: (..., B, 4)
    c = torch.cos(x[..., 3:6])
    s = torch.sin(x[..., 3:6])
    cf, ct, cp = c.unbind(-1)
    sf, st, sp = s.unbind(-1)
    w = x[..., 9:12]
    p, q, r = w.unbind(-1)
    a = sf * q + cf * r
    inv_ct = 1.0 / ct
    euler_dot = torch.stack((p + a * st * inv_ct, cf * q - sf * r, a * inv_ct), -1)
    stcf = st * cf
    a_t = u[..., 0] * body.inv_mass
    acc = torch.stack(
        (
            a_t * (cp * stcf + sp * sf),
            a_t * (sp * stcf - cp * sf),
            a_t * (ct * cf) - body.gravity_m_s2,
        ),
        -1,
    )
    Jw = _matvec(body.inertia, w)
    w_dot = _matvec(body.inertia_inv, u[..., 1:4] - torch.linalg.cross(w, Jw))
    return torch.cat((x[..., 6:9], euler_dot, acc, w_dot), -1)


def step(x: Tensor, u: Tensor, body: RigidBody) -> Tensor:
    """One RK4 step ``F(x, u)`` with ``u`` held: x (..., B, 12), u (..., B, 4) -> (..., B, 12)."""
    # x: (..., B, 12), u: (..., B, 4)
    h = body.dt_s
    k1 = derivative(x, u, body)
    k2 = derivative(x + (0.5 * h) * k1, u, body)
    k3 = derivative(x + (0.5 * h) * k2, u, body)
    k4 = derivative(x + h * k3, u, body)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _hat(v: Tensor) -> Tensor:
    # v: (..., 3) -> (..., 3, 3) with hat(v) w = v × w
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    out: Tensor = torch.stack((o, -z, y, z, o, -x, -y, x, o), -1).reshape(*v.shape[:-1], 3, 3)
    return out


def continuous_jacobians(x: Tensor, u: Tensor, body: RigidBody) -> tuple[Tensor, Tensor, Tensor]:
    """``(f, A, B)``: f (..., B, 12), A = ∂f/∂x (..., B, 12, 12), B = ∂f/∂u (..., B, 12, 4)."""
    # x: (..., B, 12), u: (..., B, 4)
    f = derivative(x, u, body)
    batch = x.shape[:-1]
    c = torch.cos(x[..., 3:6])
    s = torch.sin(x[..., 3:6])
    cf, ct, cp = c.unbind(-1)
    sf, st, sp = s.unbind(-1)
    w = x[..., 9:12]
    q, r = w[..., 1], w[..., 2]
    inv_ct = 1.0 / ct
    tt = st * inv_ct
    sec2 = inv_ct * inv_ct
    a = sf * q + cf * r
    da = cf * q - sf * r
    zero = torch.zeros_like(ct)
    one = torch.ones_like(ct)
    # Euler-rate rows (3 x 12 restricted to columns φ, θ and ω).
    rows_e = torch.stack(
        (
            torch.stack((da * tt, a * sec2, one, sf * tt, cf * tt), -1),
            torch.stack((-a, zero, zero, cf, -sf), -1),
            torch.stack((da * inv_ct, a * st * sec2, zero, sf * inv_ct, cf * inv_ct), -1),
        ),
        -2,
    )  # (..., 3, 5)
    a_t = (u[..., 0] * body.inv_mass).unsqueeze(-1)
    stcf = st * cf
    z_b = torch.stack((cp * stcf + sp * sf, sp * stcf - cp * sf, ct * cf), -1)
    dz = torch.stack(
        (
            torch.stack((-cp * st * sf + sp * cf, -sp * st * sf - cp * cf, -ct * sf), -1),
            torch.stack((cp * ct * cf, sp * ct * cf, -st * cf), -1),
            torch.stack((-sp * stcf + cp * sf, cp * stcf + sp * sf, zero), -1),
        ),
        -1,
    )  # (..., 3, 3): column j = ∂z_B/∂Θ_j
    Jb = body.inertia.expand(*batch, 3, 3)
    Jinv = body.inertia_inv.expand(*batch, 3, 3)
    Jw = _matvec(body.inertia, w)
    dw = Jinv @ (_hat(Jw) - _hat(w) @ Jb)
    A = x.new_zeros(*batch, 12, 12)
    A[..., 0:3, 6:9] = torch.eye(3, dtype=x.dtype, device=x.device)
    A[..., 3:6, 3:5] = rows_e[..., 0:2]
    A[..., 3:6, 9:12] = rows_e[..., 2:5]
    A[..., 6:9, 3:6] = a_t.unsqueeze(-1) * dz
    A[..., 9:12, 9:12] = dw
    B = x.new_zeros(*batch, 12, 4)
    B[..., 6:9, 0] = z_b * body.inv_mass.unsqueeze(-1)
    B[..., 9:12, 1:4] = Jinv
    return f, A, B


def step_jacobians(x: Tensor, u: Tensor, body: RigidBody) -> tuple[Tensor, Tensor, Tensor]:
    """RK4 next state and its Jacobians ``(x⁺, F_x, F_u)`` by the chain rule.

    Args:
        x: (..., B, 12) state.
        u: (..., B, 4) input.
        body: model parameters.

    Returns:
        x⁺ (..., B, 12), F_x (..., B, 12, 12), F_u (..., B, 12, 4).
    """
    # x: (..., B, 12), u: (..., B, 4)
    h = body.dt_s
    eye = torch.eye(12, dtype=x.dtype, device=x.device)
    k1, A1, B1 = continuous_jacobians(x, u, body)
    k2, A2, B2 = continuous_jacobians(x + (0.5 * h) * k1, u, body)
    k3, A3, B3 = continuous_jacobians(x + (0.5 * h) * k2, u, body)
    k4, A4, B4 = continuous_jacobians(x + h * k3, u, body)
    d2x = A2 @ (eye + (0.5 * h) * A1)
    d2u = A2 @ ((0.5 * h) * B1) + B2
    d3x = A3 @ (eye + (0.5 * h) * d2x)
    d3u = A3 @ ((0.5 * h) * d2u) + B3
    d4x = A4 @ (eye + h * d3x)
    d4u = A4 @ (h * d3u) + B4
    x_next = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    Fx = eye + (h / 6.0) * (A1 + 2.0 * (d2x + d3x) + d4x)
    Fu = (h / 6.0) * (B1 + 2.0 * (d2u + d3u) + d4u)
    return x_next, Fx, Fu


__all__ = [
    "RigidBody",
    "continuous_jacobians",
    "derivative",
    "make_rigid_body",
    "step",
    "step_jacobians",
]
