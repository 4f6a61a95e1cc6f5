"""Differentiable MPC: batched box-constrained iLQR with one-step, k-step, unrolled and
implicit gradients."""

from impc.control.cost import CostWeights
from impc.control.mpc import MPC, MPCConfig, MPCSolution, hover_reference
from impc.control.settings import GradMode, ILQRConfig

__all__ = [
    "MPC",
    "CostWeights",
    "GradMode",
    "ILQRConfig",
    "MPCConfig",
    "MPCSolution",
    "hover_reference",
]
