r"""The optimal-control problem the solver sees, built from the user-facing data.

The decision variable is :math:`\nu_k = [x_k; v_k]` with controls :math:`v` mapped to the
wrench by :math:`u = M v`: in ``rotor`` mode :math:`v` are the four rotor thrusts and
:math:`M` the mixer; in ``wrench`` mode :math:`M = I`. With :math:`T = \mathrm{blkdiag}(I, M)`
the paper's stage cost :math:`\Delta\mu^\top Q \Delta\mu + p^\top \Delta\mu` becomes

.. math::
    \ell_k = \tfrac12 \Delta\nu^\top C \Delta\nu + c^\top \Delta\nu,\qquad
    C = 2\,T^\top \mathrm{sym}(Q)\,T,\quad c = T^\top p,\quad
    \nu^{ref} = [x^{ref};\ M^{-1}u^{ref}],

exactly (no constant dropped). Internally everything is time-major, ``(N, B, ...)``.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.control.memo import LastCall
from impc.control.model import RigidBody, make_rigid_body, step


class OCPData(NamedTuple):
    """Differentiable problem data, batch-major, every tensor with the full batch B.

    Attributes:
        x_init: (B, 12) initial state.
        mass_kg: (B,) mass.
        inertia_kgm2: (B, 3, 3) inertia.
        Q: (B, N, 16, 16) stage weights on Δμ.
        p: (B, N, 16) stage linear weights on Δμ.
        x_ref: (B, N, 12) state reference of stages 0..N-1.
        u_ref: (B, N, 4) wrench reference.
        Q_N: (B, 12, 12) terminal weight.
        p_N: (B, 12) terminal linear weight.
        x_ref_N: (B, 12) terminal state reference.
    """

    x_init: Tensor
    mass_kg: Tensor
    inertia_kgm2: Tensor
    Q: Tensor
    p: Tensor
    x_ref: Tensor
    u_ref: Tensor
    Q_N: Tensor
    p_N: Tensor  # noqa: N815
    x_ref_N: Tensor  # noqa: N815


class OCPStatic(NamedTuple):
    """Non-differentiable problem data.

    Attributes:
        mix: (4, 4) M with u = M v (identity in wrench mode).
        lower: (B, 4) lower bound on v.
        upper: (B, 4) upper bound on v.
        dt_s: RK4 step, s.
        gravity_m_s2: g, m/s².
    """

    mix: Tensor
    lower: Tensor
    upper: Tensor
    dt_s: float
    gravity_m_s2: float


class Problem(NamedTuple):
    """Time-major problem in the decision variables (see module docstring).

    Attributes:
        body: model parameters.
        x_init: (B, 12).
        C: (N, B, 16, 16) stage Hessian in ν.
        c: (N, B, 16) stage linear term in ν.
        nu_ref: (N, B, 16) reference in ν.
        C_N: (B, 12, 12) terminal Hessian.
        c_N: (B, 12) terminal linear term.
        x_ref_N: (B, 12).
        mix: (4, 4) M.
        lower: (B, 4), upper: (B, 4) box on v.
    """

    body: RigidBody
    x_init: Tensor
    C: Tensor
    c: Tensor
    nu_ref: Tensor
    C_N: Tensor
    c_N: Tensor  # noqa: N815
    x_ref_N: Tensor  # noqa: N815
    mix: Tensor
    lower: Tensor
    upper: Tensor

    @property
    def horizon(self) -> int:
        """N."""
        return int(self.C.shape[0])


def hover_reference(
    x_init: Tensor, mass_kg: Tensor, horizon: int, gravity_m_s2: float
) -> tuple[Tensor, Tensor]:
    """Hover at the current position: zero attitude, velocity and rates, ``u = [m g, 0, 0, 0]``.

    Args:
        x_init: (B, 12) current state (its position is held).
        mass_kg: (B,) or () model mass (the thrust reference depends on it).
        horizon: N.
        gravity_m_s2: g.

    Returns:
        ``x_ref`` (B, N+1, 12) and ``u_ref`` (B, N, 4).
    """
    # x_init: (B, 12)
    B = x_init.shape[0]
    x_ref = torch.zeros(B, horizon + 1, 12, dtype=x_init.dtype, device=x_init.device)
    x_ref[..., 0:3] = x_init[:, None, 0:3].detach()
    T = (mass_kg * gravity_m_s2).expand(B)
    zeros = torch.zeros(B, 3, dtype=x_init.dtype, device=x_init.device)
    u_ref = torch.cat((T.unsqueeze(-1), zeros), -1).unsqueeze(1).expand(B, horizon, 4)
    return x_ref, u_ref


def _solve_mixer(M: Tensor, u: Tensor) -> Tensor:
    """v with ``M v = u`` over the last axis: u (..., 4) -> (..., 4)."""
    v: Tensor = torch.linalg.solve(M, u.unsqueeze(-1)).squeeze(-1)
    return v


_mixer_solve = LastCall(_solve_mixer)  # the hover reference is the same at every call


def build_problem(data: OCPData, static: OCPStatic) -> Problem:
    """Transform :class:`OCPData` into the solver's :class:`Problem` (differentiably)."""
    # data.Q: (B, N, 16, 16) -> C: (N, B, 16, 16)
    M = static.mix
    T = torch.zeros(16, 16, dtype=M.dtype, device=M.device)
    T[:12, :12] = torch.eye(12, dtype=M.dtype, device=M.device)
    T[12:, 12:] = M
    Qs = 0.5 * (data.Q + data.Q.mT)
    C = 2.0 * (T.mT @ Qs @ T)
    c = data.p @ T
    v_ref = _mixer_solve(M, data.u_ref)
    nu_ref = torch.cat((data.x_ref, v_ref), -1)
    body = make_rigid_body(data.mass_kg, data.inertia_kgm2, static.dt_s, static.gravity_m_s2)
    return Problem(
        body=body,
        x_init=data.x_init,
        C=C.transpose(0, 1),
        c=c.transpose(0, 1),
        nu_ref=nu_ref.transpose(0, 1),
        C_N=data.Q_N + data.Q_N.mT,
        c_N=data.p_N,
        x_ref_N=data.x_ref_N,
        mix=M,
        lower=static.lower,
        upper=static.upper,
    )


def to_wrench(v: Tensor, mix: Tensor) -> Tensor:
    """``u = M v`` over the last axis: v (..., 4) -> (..., 4)."""
    return v @ mix.mT


def rollout(problem: Problem, v: Tensor) -> Tensor:
    """Open-loop RK4 rollout: v (N, B, 4) -> x (N+1, B, 12) from ``problem.x_init``."""
    # v: (N, B, 4)
    u = to_wrench(v, problem.mix)
    xs = [problem.x_init]
    for k in range(v.shape[0]):
        xs.append(step(xs[-1], u[k], problem.body))
    return torch.stack(xs, 0)


def total_cost(problem: Problem, x: Tensor, v: Tensor) -> Tensor:
    """Objective for trajectories x (..., N+1, B, 12), v (..., N, B, 4) -> (..., B)."""
    # x: (..., N+1, B, 12), v: (..., N, B, 4)
    d = torch.cat((x[..., :-1, :, :], v), -1) - problem.nu_ref
    Cd = (problem.C @ d.unsqueeze(-1)).squeeze(-1)
    stage = (d * (0.5 * Cd + problem.c)).sum(-1).sum(-2)
    dN = x[..., -1, :, :] - problem.x_ref_N
    CdN = (problem.C_N @ dN.unsqueeze(-1)).squeeze(-1)
    return stage + (dN * (0.5 * CdN + problem.c_N)).sum(-1)


def stage_gradients(problem: Problem, x: Tensor, v: Tensor) -> tuple[Tensor, Tensor]:
    """Cost gradients: stage ∇_ν ℓ_k (N, B, 16) and terminal ∇ℓ_N (B, 12)."""
    # x: (N+1, B, 12), v: (N, B, 4)
    d = torch.cat((x[:-1], v), -1) - problem.nu_ref
    g = (problem.C @ d.unsqueeze(-1)).squeeze(-1) + problem.c
    dN = x[-1] - problem.x_ref_N
    gN = (problem.C_N @ dN.unsqueeze(-1)).squeeze(-1) + problem.c_N
    return g, gN


__all__ = [
    "OCPData",
    "OCPStatic",
    "Problem",
    "build_problem",
    "hover_reference",
    "rollout",
    "stage_gradients",
    "to_wrench",
    "total_cost",
]
