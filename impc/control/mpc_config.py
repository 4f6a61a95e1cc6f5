"""The MPC module's settings: horizon, step, limits, weights, gradients and backend."""

from __future__ import annotations

import math
from typing import Literal, Self

from pydantic import Field, model_validator

from impc.config import StrictConfig
from impc.control.cost import CostWeights
from impc.control.ilqr.backend import Backend
from impc.control.settings import GradMode, ILQRConfig

LimitMode = Literal["rotor", "wrench", "none"]


class MPCConfig(StrictConfig):
    """MPC settings; immutable.

    Attributes:
        horizon: N, number of control intervals.
        dt_s: RK4 step and control interval, s.
        limits: ``"rotor"`` box on rotor thrusts, ``"wrench"`` box on [T, τ], ``"none"``.
        wrench_min: lower [T, τx, τy, τz] for ``"wrench"`` (None: the smallest wrench
            the rotors reach per axis).
        wrench_max: upper [T, τx, τy, τz] for ``"wrench"`` (None: the largest per axis).
        weights: default diagonal Q and terminal Q_N (used when forward gets no Q / Q_N).
        grad_mode: how gradients are computed.
        k_steps: passes differentiated by ``GradMode.K_STEP``.
        exact_hessian: ``GradMode.IMPLICIT`` keeps the dynamics curvature in the adjoint.
        warm_start: start from the previous call's solution shifted by one step.
        solver: iLQR settings.
        backend: solve phase: ``"numba"`` (float64 CPU, no gradient or
            ``GradMode.IMPLICIT``), ``"torch"`` (any dtype/device, every grad mode) or
            ``"auto"`` (numba where it applies, else torch):
            :func:`impc.control.ilqr.backend.select_backend`.
    """

    horizon: int = 20
    dt_s: float = 0.02
    limits: LimitMode = "rotor"
    wrench_min: tuple[float, float, float, float] | None = None
    wrench_max: tuple[float, float, float, float] | None = None
    weights: CostWeights = Field(default_factory=CostWeights)
    grad_mode: GradMode = GradMode.IMPLICIT
    k_steps: int = 5
    exact_hessian: bool = True
    warm_start: bool = True
    solver: ILQRConfig = Field(default_factory=ILQRConfig)
    backend: Backend = "auto"

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f"dt_s must be positive, got {self.dt_s}")
        if self.k_steps < 1:
            raise ValueError(f"k_steps must be >= 1, got {self.k_steps}")
        if (self.wrench_min is None) != (self.wrench_max is None):
            raise ValueError("wrench_min and wrench_max must be given together")
        if self.wrench_min is not None and self.wrench_max is not None:
            for i, (lo, hi) in enumerate(zip(self.wrench_min, self.wrench_max, strict=True)):
                if not lo <= hi:
                    raise ValueError(f"wrench_min[{i}] = {lo} exceeds wrench_max[{i}] = {hi}")
        return self


__all__ = ["LimitMode", "MPCConfig"]
