"""The numba solver's arguments: a batch of problems as batch-major numpy arrays.

:func:`pack` turns a :class:`~impc.control.problem.Problem` (time-major tensors) into the
kernel's arguments (:class:`Packed`); the solve's own arrays come back as a
:class:`KernelSolution`, which the adjoint (:mod:`.numba_adjoint`) reads as they are.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.arrays import F64, I8, Mask
from impc.control.ilqr import numba_settings as ks
from impc.control.problem import OCPData, OCPStatic, Problem, build_problem
from impc.control.settings import ILQRConfig

# Kernel arguments of a batch (all batch-major): the problem data, the bodies, the packed
# settings (numba_settings.pack_settings) and the outputs.
Data = tuple[F64, F64, F64, F64, F64, F64, F64, F64, F64, F64, F64]
# (x_init, C, c, nu_ref, C_N, c_N, x_ref_N, mix, lower, upper, v_init)
Bodies = tuple[F64, F64, F64, float, float]  # (1/m (B,), J, J⁻¹, g, dt)
Params = tuple[F64, F64, F64]  # (scalars, alphas, qp_steps)


def _np(t: Tensor) -> F64:
    out: F64 = t.detach().contiguous().numpy()
    return out


def compact_problem(data: OCPData, static: OCPStatic) -> Problem:
    """:func:`build_problem` keeping a broadcast stage weight broadcast.

    ``MPC.forward`` expands one (16, 16) weight to (B, N, 16, 16); building C from the
    expanded view would form B·N identical products and copy them into the kernel. Here a
    batch or time axis of ``data.Q`` with stride 0 is cut to length 1, so the problem's ``C``
    is (1|N, 1|B, 16, 16): valid input for :func:`.numba_backend.solve` only.
    """
    Q = data.Q
    for d in (0, 1):
        if Q.shape[d] > 1 and Q.stride(d) == 0:
            Q = Q.narrow(d, 0, 1)
    return build_problem(data._replace(Q=Q), static)


class Packed(NamedTuple):
    """One batch as the kernel takes it (batch-major numpy arrays; see :data:`Data`)."""

    data: Data
    bodies: Bodies
    params: Params


ProblemArrays = tuple[F64, F64, F64, F64, F64, F64, F64]  # (C, c, nu_ref, C_N, c_N, x_ref_N, mix)


def problem_arrays(problem: Problem) -> tuple[ProblemArrays, Bodies]:
    """The problem's weights, references and mixer, and its bodies, batch-major (views
    where they already are)."""
    body = problem.body
    arrays = (
        _np(problem.C.transpose(0, 1)), _np(problem.c.transpose(0, 1)),
        _np(problem.nu_ref.transpose(0, 1)), _np(problem.C_N), _np(problem.c_N),
        _np(problem.x_ref_N), _np(problem.mix),
    )  # fmt: skip
    bodies = (
        _np(body.inv_mass), _np(body.inertia), _np(body.inertia_inv), float(body.gravity_m_s2),
        float(body.dt_s),
    )  # fmt: skip
    return arrays, bodies


def pack(problem: Problem, v_init: Tensor, config: ILQRConfig) -> Packed:
    """The kernel's arguments for ``problem`` from ``v_init`` (N, B, 4) (views where it can).

    Raises:
        ValueError: the problem is not float64 on the CPU.
    """
    # v_init: (N, B, 4); problem tensors time-major, passed batch-major to the kernel
    if v_init.dtype != torch.float64 or v_init.device.type != "cpu":
        raise ValueError("the numba solver needs float64 tensors on the CPU")
    arrays, bodies = problem_arrays(problem)
    data = (_np(problem.x_init), *arrays, _np(problem.lower), _np(problem.upper),
            _np(v_init.transpose(0, 1)))  # fmt: skip
    packed = ks.pack_settings(config)
    return Packed(data, bodies, (packed.scalars, packed.alphas, packed.qp_steps))


class KernelSolution(NamedTuple):
    """The kernel's batch-major solution, kept for the numba adjoint.

    Attributes:
        x: (B, N+1, 12) states; v: (B, N, 4) controls; side: (B, N, 4) clamped set.
        Fxv: (B, N, 12, 16) ``[F_x | F_v]`` along (x, v) where ``fresh``, else stale.
        fresh: (B,) the solve stopped at its convergence test, so Fxv is the solution's.
    """

    x: F64
    v: F64
    side: I8
    Fxv: F64
    fresh: Mask


__all__ = [
    "Bodies",
    "Data",
    "KernelSolution",
    "Packed",
    "Params",
    "ProblemArrays",
    "compact_problem",
    "pack",
    "problem_arrays",
]
