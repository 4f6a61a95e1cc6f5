r"""The paper's quadratic tracking cost (eq. imoc02) and its default attitude weights.

Per stage :math:`k = 0..N-1`, with :math:`\mu_k = [x_k; u_k]` and
:math:`\Delta\mu_k = \mu_k - \mu_k^{ref}`,

.. math::
    \ell_k = \Delta\mu_k^\top Q_k \Delta\mu_k + p_k^\top \Delta\mu_k,
    \qquad
    \ell_N = \Delta x_N^\top Q_N \Delta x_N + p_N^\top \Delta x_N ,

(no ½: the paper's form; PyPose's ``½ τᵀQτ + pᵀτ`` on absolute τ equals it with
:math:`Q_{pp} = 2Q` and :math:`p_{pp} = p - 2Q\mu^{ref}`, up to a constant). The Euler-angle
error is the plain difference :math:`\Theta - \Theta^{ref}`, adequate for attitude control
around hover (|angles| well below the 90° pitch singularity, no yaw wrap in a 0.4 s horizon).
"""

from __future__ import annotations

import torch
from pydantic import Field
from torch import Tensor

from impc.config import StrictConfig
from impc.dynamics.state import INPUT_DIM, STATE_DIM

MU_DIM = STATE_DIM + INPUT_DIM


class CostWeights(StrictConfig):
    """Diagonal default weights of :math:`Q` (units: per squared SI unit of each entry).

    Attitude and body rates dominate; velocity is weighted lightly so the vehicle does not
    drift away in hover; position is not tracked (an attitude controller). Control weights
    penalise the deviation from the hover input ``[m g, 0, 0, 0]``.

    Attributes:
        position: weight on r_W error, 1/m².
        euler: weight on (φ, θ, ψ) error, 1/rad².
        velocity: weight on v_W error, s²/m².
        rate: weight on ω_B error, s²/rad².
        thrust: weight on collective-thrust deviation, 1/N².
        torque: weight on body-torque deviation, 1/(N·m)².
        terminal_factor: Q_N = terminal_factor · Q_xx (0 disables the terminal cost).
    """

    position: float = Field(0.0, ge=0.0)
    euler: float = Field(400.0, ge=0.0)
    velocity: float = Field(1.0, ge=0.0)
    rate: float = Field(4.0, ge=0.0)
    thrust: float = Field(0.02, gt=0.0)
    torque: float = Field(2.0, gt=0.0)
    terminal_factor: float = Field(10.0, ge=0.0)

    def diagonal(self, dtype: torch.dtype = torch.float64) -> Tensor:
        """The 16 diagonal entries of Q: (16,)."""
        w = [self.position] * 3 + [self.euler] * 3 + [self.velocity] * 3 + [self.rate] * 3
        return torch.tensor([*w, self.thrust, self.torque, self.torque, self.torque], dtype=dtype)

    def stage_matrix(self, dtype: torch.dtype = torch.float64) -> Tensor:
        """Stage weight Q: (16, 16)."""
        return torch.diag(self.diagonal(dtype))

    def terminal_matrix(self, dtype: torch.dtype = torch.float64) -> Tensor:
        """Terminal weight Q_N = terminal_factor · Q_xx: (12, 12)."""
        return self.terminal_factor * torch.diag(self.diagonal(dtype)[:STATE_DIM])


def quadratic_cost(delta: Tensor, Q: Tensor, p: Tensor) -> Tensor:
    """``Δᵀ Q Δ + pᵀ Δ`` over the last axis: delta (..., n), Q (..., n, n), p (..., n) -> (...)."""
    # delta: (..., n), Q: (..., n, n), p: (..., n)
    Qd = (Q @ delta.unsqueeze(-1)).squeeze(-1)
    return (delta * (Qd + p)).sum(-1)


__all__ = ["MU_DIM", "CostWeights", "quadratic_cost"]
