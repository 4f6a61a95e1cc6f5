"""Differentiable MPC: batched box-constrained iLQR with one-step, k-step, unrolled and
implicit gradients."""

from impc.control.cost import CostWeights
from impc.control.gradients import GradMode
from impc.control.ilqr import ILQRConfig
from impc.control.mpc import MPC, MPCConfig, MPCSolution, hover_reference

__all__ = [
    "MPC",
    "CostWeights",
    "GradMode",
    "ILQRConfig",
    "MPCConfig",
    "MPCSolution",
    "hover_reference",
]
