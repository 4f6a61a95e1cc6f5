"""Several variants in one batch: each controller and estimator on its own slice of it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from impc.arrays import F64
from impc.estimation.strapdown_fast import FastStrapdown
from impc.sim.plant import Controller, Estimator, EstimatorFactory


class StackedController:
    """Several controllers over consecutive slices of one batch."""

    def __init__(self, parts: Sequence[tuple[Controller, int]]) -> None:
        self.parts = list(parts)

    def reset(self, batch: int) -> None:
        """Reset every part to its own slice size."""
        if batch != sum(n for _, n in self.parts):
            raise ValueError(f"batch {batch} != the slices' {sum(n for _, n in self.parts)}")
        for c, n in self.parts:
            c.reset(n)

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Each part's wrench (n, 4) for its slice, concatenated: (B, 4) float64."""
        out, i = [], 0
        for c, n in self.parts:
            out.append(c(t_s, x_est[i : i + n]).detach().to(torch.float64))
            i += n
        return torch.cat(out)


class StackedEstimator:
    """Several estimators over consecutive slices of one batch."""

    def __init__(self, parts: Sequence[tuple[Estimator, int]]) -> None:
        self.parts = list(parts)

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Each part's samples (its slice, contiguous) to it."""
        i = 0
        for e, n in self.parts:
            e.update_block(
                np.ascontiguousarray(gyro[i : i + n]), np.ascontiguousarray(accel[i : i + n]), dt_s
            )
            i += n

    def state12(self) -> F64:
        """The parts' estimates, concatenated (B, 12)."""
        return np.concatenate([e.state12() for e, _ in self.parts])


def stacked_estimator(parts: Sequence[tuple[EstimatorFactory | None, int]]) -> EstimatorFactory:
    """An estimator factory whose slices are built by each part's factory (None: strapdown)."""

    def make(R: F64, v: F64, p: F64) -> Estimator:
        built, i = [], 0
        for f, n in parts:
            sl = slice(i, i + n)
            args = (R[sl].copy(), v[sl].copy(), p[sl].copy())
            built.append((f(*args) if f is not None else FastStrapdown(*args), n))
            i += n
        return StackedEstimator(built)

    return make


__all__ = ["StackedController", "StackedEstimator", "stacked_estimator"]
