""":class:`~impc.control.settings.ILQRConfig` packed as the plain arrays the numba kernels take.

numba kernels cannot read a dataclass, so :func:`pack_settings` -- the one place that does
it -- writes every field into float64 arrays; the kernels read them by the index constants
below, never by a bare position.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from impc.arrays import F64
from impc.control.settings import ILQRConfig

# Field order of ``KernelSettings.scalars``.
MAX_ITERATIONS, TOL_STEP, REG_INIT, REG_MIN, REG_MAX, REG_FACTOR, ARMIJO = range(7)
ARMIJO_NOISE, QP_MAX_ITERATIONS, QP_TOL, QP_ARMIJO = range(7, 11)
N_SCALARS = 11


class KernelSettings(NamedTuple):
    """The settings as kernel arguments.

    Attributes:
        scalars: (N_SCALARS,) the scalar fields, at the index constants of this module
            (integers stored as floats).
        alphas: the line search's step lengths, ``(1, *alphas_fallback)``.
        qp_steps: the box QP's step lengths.
    """

    scalars: F64
    alphas: F64
    qp_steps: F64


def pack_settings(config: ILQRConfig) -> KernelSettings:
    """Every field of ``config`` as :class:`KernelSettings`."""
    scalars = np.empty(N_SCALARS, dtype=np.float64)
    scalars[MAX_ITERATIONS] = config.max_iterations
    scalars[TOL_STEP] = config.tol_step
    scalars[REG_INIT] = config.reg_init
    scalars[REG_MIN] = config.reg_min
    scalars[REG_MAX] = config.reg_max
    scalars[REG_FACTOR] = config.reg_factor
    scalars[ARMIJO] = config.armijo
    scalars[ARMIJO_NOISE] = config.armijo_noise
    scalars[QP_MAX_ITERATIONS] = config.qp_max_iterations
    scalars[QP_TOL] = config.qp_tol
    scalars[QP_ARMIJO] = config.qp_armijo
    return KernelSettings(
        scalars,
        np.array((1.0, *config.alphas_fallback), dtype=np.float64),
        np.array(config.qp_steps, dtype=np.float64),
    )


__all__ = [
    "ARMIJO",
    "ARMIJO_NOISE",
    "MAX_ITERATIONS",
    "N_SCALARS",
    "QP_ARMIJO",
    "QP_MAX_ITERATIONS",
    "QP_TOL",
    "REG_FACTOR",
    "REG_INIT",
    "REG_MAX",
    "REG_MIN",
    "TOL_STEP",
    "KernelSettings",
    "pack_settings",
]
