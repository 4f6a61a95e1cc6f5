"""One box-constrained iLQR with named backends.

- :mod:`~impc.control.ilqr.backend`: the :class:`IlqrBackend` protocol, the ``BACKENDS``
  registry (``"torch"``, ``"numba"``), :func:`select_backend` and the table of differences.
- :mod:`~impc.control.ilqr.torch_backend` (+ :mod:`.riccati`, :mod:`.box_qp`): the batched
  torch solver, the reference, differentiable.
- :mod:`~impc.control.ilqr.numba_backend` (+ :mod:`.numba_riccati`, :mod:`.numba_model`,
  :mod:`.numba_settings`): the same algorithm as numba kernels, float64 CPU.

The settings of both are one object, :class:`impc.control.settings.ILQRConfig`; the model
they linearise is :mod:`impc.control.model` (torch, the reference that
:mod:`.numba_model` is held to).
"""

from impc.control.ilqr.result import IterationRecord, SolveResult
from impc.control.ilqr.torch_backend import (
    gauss_newton_backward,
    gn_step,
    linearise,
    solve,
    torch_solve,
)
from impc.control.settings import ILQRConfig

__all__ = [
    "ILQRConfig",
    "IterationRecord",
    "SolveResult",
    "gauss_newton_backward",
    "gn_step",
    "linearise",
    "solve",
    "torch_solve",
]
