"""The iLQR backends behind one protocol, their registry, and which one runs.

Two implementations of the same solve phase (:class:`IlqrBackend`):

- ``"torch"``: :func:`torch_backend.torch_solve`, batched torch on any dtype and device, the
  reference; every :class:`~impc.control.settings.GradMode` differentiates its iterates.
- ``"numba"``: :func:`numba_backend.numba_solve`, one ``@njit`` kernel per problem (float64,
  CPU); gradients only through ``GradMode.IMPLICIT``, whose adjoint runs in numba too
  (:mod:`.numba_adjoint`).

:func:`select_backend` is the one rule that picks between them. Where the two differ is
listed in :data:`DIFFERENCES`, one test each in ``tests/unit/control/test_backends.py``.
"""

from __future__ import annotations

from typing import Literal, NamedTuple, Protocol

import torch
from torch import Tensor

from impc.control.ilqr.numba_backend import numba_solve
from impc.control.ilqr.result import SolveResult
from impc.control.ilqr.torch_backend import torch_solve
from impc.control.problem import OCPData, OCPStatic
from impc.control.settings import GradMode, ILQRConfig

Backend = Literal["auto", "torch", "numba"]


class IlqrBackend(Protocol):
    """The solve phase of one batch of problems (no graph: call under ``torch.no_grad()``)."""

    def __call__(
        self, data: OCPData, static: OCPStatic, v_init: Tensor, config: ILQRConfig
    ) -> SolveResult:
        """Solve from ``v_init`` (N, B, 4); :class:`SolveResult` time-major."""
        ...


BACKENDS: dict[str, IlqrBackend] = {"torch": torch_solve, "numba": numba_solve}
"""The backends by name."""


def select_backend(
    requested: Backend,
    dtype: torch.dtype,
    device: torch.device,
    needs_grad: bool,
    grad_mode: GradMode,
) -> str:
    """Which backend runs a solve: a key of :data:`BACKENDS`.

    numba applies to float64 CPU problems that need no gradient or are differentiated by
    ``GradMode.IMPLICIT``. ``"auto"`` takes numba where it applies, else torch; ``"torch"``
    always torch; ``"numba"`` numba, or ValueError where it does not apply. The batch size
    plays no part (it only chooses numba's serial or threaded kernel).

    Args:
        requested: ``MPCConfig.backend``.
        dtype: dtype of the problem.
        device: device of the problem.
        needs_grad: whether the solution must carry gradients.
        grad_mode: how they are computed.
    """
    if requested == "torch":
        return "torch"
    applies = dtype == torch.float64 and device.type == "cpu"
    applies = applies and (not needs_grad or grad_mode is GradMode.IMPLICIT)
    if requested == "numba" and not applies:
        raise ValueError(
            "MPCConfig.backend='numba' needs float64 CPU tensors and, with gradients, "
            f"grad_mode=IMPLICIT (got {dtype}, {device.type}, "
            f"{grad_mode.name}); use backend='auto' or 'torch'"
        )
    return "numba" if applies else "torch"


class Difference(NamedTuple):
    """One way the backends differ.

    Attributes:
        name: short key (also the name of its test, ``test_difference_<name>``).
        torch: what the torch backend does.
        numba: what the numba backend does.
    """

    name: str
    torch: str
    numba: str


DIFFERENCES: tuple[Difference, ...] = (
    Difference(
        "dtype_device",
        "any dtype, any device",
        "float64 on the CPU only (ValueError otherwise; 'auto' falls back to torch)",
    ),
    Difference(
        "grad_modes",
        "every GradMode (ONE_STEP, K_STEP, UNROLL replay its iterates)",
        "no gradient, or GradMode.IMPLICIT (torch adjoint on the numba solution: the same "
        "gradient to 1e-7)",
    ),
    Difference(
        "history",
        "records each iteration when asked (record=True, for UNROLL)",
        "never records: SolveResult.history is empty",
    ),
    Difference(
        "side_after_convergence",
        "a problem that converged before the batch stops keeps taking backward passes with "
        "λ growing; its side is the clamped set of the batch's last pass",
        "side is the clamped set of the problem's own last backward pass, the same in any "
        "batch (x, v, cost, converged agree with torch to rounding either way)",
    ),
    Difference(
        "not_positive_definite",
        "a stage with Q_vv + λI not positive definite marks the pass not ok (step rejected) "
        "and finishes it with the invalid factor; its k warm-starts the next box QPs",
        "the pass stops at that stage (not ok, step rejected) and the next box QPs start "
        "cold; the observable outcome (step rejected, λ raised) is the same",
    ),
)
"""Every behaviour difference between the backends (none in converged operation)."""

__all__ = [
    "BACKENDS",
    "DIFFERENCES",
    "Backend",
    "Difference",
    "IlqrBackend",
    "select_backend",
]
