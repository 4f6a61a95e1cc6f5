"""The iLQR's settings: every constant and tolerance of both backends, in one object.

:class:`ILQRConfig` is the one place where the solver's numbers live: the outer iteration
(cap, step tolerance, Levenberg–Marquardt schedule), the line search (Armijo c₁, the fallback
step lengths tried after α = 1, the round-off floor of the sufficient-decrease test) and the
per-stage box QP (iteration cap, tolerance, Armijo c₁, step lengths). The torch backend
reads the fields directly; the numba kernels get them packed as plain arrays by the one
function :func:`impc.control.ilqr.numba_backend.pack_settings`. :class:`GradMode` (how
gradients flow) sits here too, so the choice of backend
(:func:`impc.control.ilqr.backend.select_backend`) needs no solver import. Torch-free.
"""

from __future__ import annotations

import enum
from typing import Self

from pydantic import model_validator

from impc.config import StrictConfig


class GradMode(enum.Enum):
    """How gradients flow from the MPC solution to its inputs."""

    ONE_STEP = "one_step"
    """One extra differentiable iLQR pass at the fixed point (PyPose, the paper)."""
    K_STEP = "k_step"
    """k differentiable passes from the fixed point (truncated fixed-point series)."""
    UNROLL = "unroll"
    """Every iteration of the solve replayed differentiably (memory ∝ iterations)."""
    IMPLICIT = "implicit"
    """Implicit differentiation of the KKT conditions by one adjoint LQR."""


class ILQRConfig(StrictConfig):
    """Solver settings (both backends); immutable.

    Attributes:
        max_iterations: iteration cap per solve.
        tol_step: convergence when the largest feed-forward step ``max|k|`` (units of the
            decision variable: N for rotor thrusts) falls below this.
        reg_init: initial Levenberg–Marquardt λ on Q_vv.
        reg_min: λ floor (accepted steps divide λ by ``reg_factor`` down to this).
        reg_max: λ cap; a problem reaching it stops (reported not converged).
        reg_factor: λ multiplier on rejection / divisor on acceptance.
        armijo: c₁ of the sufficient-decrease test.
        alphas_fallback: step lengths tried, in order, when α = 1 is rejected.
        armijo_noise: relative round-off floor of the sufficient-decrease test: a step whose
            expected decrease is below ``armijo_noise · (1 + |J|)`` is accepted when it does
            not raise the cost by more than that.
        qp_max_iterations: projected-Newton iteration cap of each stage's box QP.
        qp_tol: box QP stops when the free-set gradient is below ``qp_tol · (1 + |g|)``.
        qp_armijo: c₁ of the box QP's projected line search.
        qp_steps: the box QP's step lengths (the last is always accepted).
    """

    max_iterations: int = 50
    tol_step: float = 1e-3
    reg_init: float = 1e-6
    reg_min: float = 1e-9
    reg_max: float = 1e8
    reg_factor: float = 10.0
    armijo: float = 1e-4
    alphas_fallback: tuple[float, ...] = (0.5, 0.25, 0.1, 0.03, 0.01, 0.001)
    armijo_noise: float = 1e-13
    qp_max_iterations: int = 30
    qp_tol: float = 1e-12
    qp_armijo: float = 0.1
    qp_steps: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.025, 0.005)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not self.tol_step > 0:
            raise ValueError(f"tol_step must be > 0, got {self.tol_step}")
        if not 0 <= self.reg_min <= self.reg_init <= self.reg_max:
            raise ValueError("need 0 <= reg_min <= reg_init <= reg_max")
        if not self.reg_factor > 1:
            raise ValueError(f"reg_factor must be > 1, got {self.reg_factor}")
        if self.qp_max_iterations < 1:
            raise ValueError(f"qp_max_iterations must be >= 1, got {self.qp_max_iterations}")
        if not self.qp_steps:
            raise ValueError("qp_steps must not be empty")
        return self


DEFAULT_SETTINGS = ILQRConfig()
"""The default settings (what :func:`impc.control.ilqr.box_qp.solve_box_qp` defaults to)."""

__all__ = ["DEFAULT_SETTINGS", "GradMode", "ILQRConfig"]
