"""What an iLQR solve returns, whichever backend ran it."""

from __future__ import annotations

from typing import NamedTuple

from torch import Tensor


class IterationRecord(NamedTuple):
    """What one iteration did, enough to replay it differentiably.

    Attributes:
        side: (N, B, 4) clamped set of the backward pass.
        alpha: (B,) accepted step length.
        reg: (B,) λ used.
        updated: (B,) whether the problem's trajectory changed.
    """

    side: Tensor
    alpha: Tensor
    reg: Tensor
    updated: Tensor


class SolveResult(NamedTuple):
    """Converged (or best) trajectories, time-major.

    Attributes:
        x: (N+1, B, 12) states.
        v: (N, B, 4) decision controls.
        cost: (B,) objective.
        converged: (B,) convergence flags.
        iterations: iterations run (largest over the batch).
        side: (N, B, 4) clamped set at the final iterate.
        history: per-iteration records (empty unless requested).
    """

    x: Tensor
    v: Tensor
    cost: Tensor
    converged: Tensor
    iterations: int
    side: Tensor
    history: list[IterationRecord]


__all__ = ["IterationRecord", "SolveResult"]
