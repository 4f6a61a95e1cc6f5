r"""The replay residual's model step ``F_RK4,θ(x_k, u_k)`` on the solver's numba kernels.

The replay objective (:func:`impc.imperative.objectives.replay_prediction`) steps every
logged state (33,864 in the default study) through one RK4 step of the model under the
logged control, and differentiates the loss in the mass and inertia only: the states and
controls are data. In torch that is ~250 element-wise operations over (S, 12) tensors
forward and as many backward at every iteration; here it is one pass of
:func:`impc.control.ilqr.numba_model.step` per state forward and one of its reverse mode
:func:`impc.control.ilqr.numba_model.rk4_vjp` backward, whose θ-rows give
``∂(λᵀF)/∂m`` and ``∂(λᵀF)/∂J`` for the loss's ``λ = ∂L/∂x_{k+1}``.

Same mathematics as :func:`impc.dynamics.quadrotor.rk4_step` (the tests hold the values and
the gradients to it at 1e-12), not the same bits: ``J⁻¹`` is formed once and the terms are
summed in another order. The θ-gradient is summed per fixed chunk of states and then over
the chunks in order, so it does not depend on the thread count.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numba import njit, prange
from torch import Tensor

from impc.arrays import F64
from impc.control.ilqr.numba_model import JAC_ROWS, NV, NX, rk4_vjp, step
from impc.dynamics.state import GRAVITY_M_S2

#: States per chunk: the unit of the threads' work and of the θ-gradient's partial sums.
CHUNK = 512


@njit(cache=True, error_model="numpy", parallel=True)
def _forward(x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, h: float,
             out: F64) -> None:  # fmt: skip
    S = x.shape[0]
    for c in prange((S + CHUNK - 1) // CHUNK):
        work = np.empty((5, NX))
        for s in range(c * CHUNK, min(S, (c + 1) * CHUNK)):
            step(x[s], u[s], inv_mass, J, Jinv, g, h, out[s], work)


@njit(cache=True, error_model="numpy", parallel=True)
def _theta_vjp(x: F64, u: F64, lam: F64, inv_mass: float, J: F64, Jinv: F64, g: float,
               h: float, partial: F64) -> None:  # fmt: skip
    S = x.shape[0]
    for c in prange((S + CHUNK - 1) // CHUNK):
        grads = np.empty((6, NX))
        w = np.empty((4, JAC_ROWS, NV))
        acc = np.zeros(10)
        for s in range(c * CHUNK, min(S, (c + 1) * CHUNK)):
            rk4_vjp(x[s], u[s], lam[s], inv_mass, J, Jinv, g, h, grads, w, True)
            acc[0] += grads[1, 4]
            for i in range(9):
                acc[1 + i] += grads[2, i]
        partial[c] = acc


def _np(t: Tensor) -> F64:
    out: F64 = t.detach().contiguous().numpy()
    return out


class _ReplayStep(torch.autograd.Function):
    """Autograd for :func:`replay_step`: gradients reach ``mass_kg`` and ``inertia_kgm2``."""

    @staticmethod
    def forward(
        ctx: Any, x: Tensor, u: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor, dt_s: float,
        g_m_s2: float,
    ) -> Tensor:  # fmt: skip
        xn, un, J = _np(x), _np(u), _np(inertia_kgm2)
        inv_mass, Jinv = 1.0 / float(mass_kg), _np(torch.linalg.inv(inertia_kgm2))
        out = np.empty_like(xn)
        _forward(xn, un, inv_mass, J, Jinv, g_m_s2, dt_s, out)
        ctx.arrays = (xn, un, inv_mass, J, Jinv, g_m_s2, dt_s)
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx: Any, grad_out: Tensor) -> tuple[Tensor | None, ...]:
        xn, un, inv_mass, J, Jinv, g_m_s2, dt_s = ctx.arrays
        partial = np.empty(((xn.shape[0] + CHUNK - 1) // CHUNK, 10))
        _theta_vjp(xn, un, _np(grad_out), inv_mass, J, Jinv, g_m_s2, dt_s, partial)
        total = torch.from_numpy(partial.sum(axis=0))
        return None, None, total[0], total[1:].reshape(3, 3), None, None


def supports(x: Tensor, u: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor) -> bool:
    """Whether :func:`replay_step` applies: float64 CPU tensors, states and controls without
    a gradient, one (3, 3) inertia, a scalar mass (the torch reference covers the rest)."""
    return (
        x.dtype == u.dtype == mass_kg.dtype == inertia_kgm2.dtype == torch.float64
        and x.device.type == "cpu" and x.ndim == 2 and u.shape == (x.shape[0], 4)
        and mass_kg.ndim == 0 and inertia_kgm2.shape == (3, 3)
        and not (x.requires_grad or u.requires_grad)
    )  # fmt: skip


def replay_step(
    x: Tensor, u: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor, dt_s: float,
    g_m_s2: float = GRAVITY_M_S2,
) -> Tensor:  # fmt: skip
    """One RK4 step (S, 12) of every state ``x`` (S, 12) under ``u`` (S, 4), differentiable
    in ``mass_kg`` () and ``inertia_kgm2`` (3, 3) only (``x`` and ``u`` are data)."""
    out: Tensor = _ReplayStep.apply(  # type: ignore[no-untyped-call]
        x, u, mass_kg, inertia_kgm2, float(dt_s), float(g_m_s2)
    )
    return out


__all__ = ["CHUNK", "replay_step", "supports"]
