r"""The solver's RK4 quadrotor model and its Jacobians as scalar numba kernels (float64).

Same mathematics, term for term, as :mod:`impc.control.model` (tests hold the two to 1e-13):
:math:`\dot x = f(x, u)` with :math:`x = [r, \Theta, v, \omega]`, classical RK4, and the
step Jacobians by the chain rule through the four stages,

.. math::
    D_2 = A_2 [I + \tfrac h2 A_1 \mid \tfrac h2 B_1] + [0 \mid B_2],\ \dots,\quad
    [F_x \mid F_u] = [I \mid 0] + \tfrac h6 ([A_1 \mid B_1] + 2(D_2 + D_3) + D_4).

The continuous Jacobian :math:`A = \partial f/\partial x` has 36 non-zeros in four blocks
(position rows: identity on v; Euler rows: columns Θ_{φ,θ} and ω; velocity rows: columns Θ;
rate rows: columns ω), which :func:`_a_times` exploits; ``B`` has the thrust column
:math:`z_B/m` and :math:`J^{-1}`. Everything works on one problem; the solver loops over the
batch.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

F64 = npt.NDArray[np.float64]
NX = 12
NU = 4


@njit(cache=True, error_model="numpy")
def derivative(x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, out: F64) -> None:
    """Write ``out = f(x, u)`` (12,) for one state x (12,) and wrench u (4,)."""
    cf, ct, cp = math.cos(x[3]), math.cos(x[4]), math.cos(x[5])
    sf, st, sp = math.sin(x[3]), math.sin(x[4]), math.sin(x[5])
    p, q, r = x[9], x[10], x[11]
    a = sf * q + cf * r
    inv_ct = 1.0 / ct
    out[0], out[1], out[2] = x[6], x[7], x[8]
    out[3] = p + a * st * inv_ct
    out[4] = cf * q - sf * r
    out[5] = a * inv_ct
    stcf = st * cf
    a_t = u[0] * inv_mass
    out[6] = a_t * (cp * stcf + sp * sf)
    out[7] = a_t * (sp * stcf - cp * sf)
    out[8] = a_t * (ct * cf) - g
    jw0 = J[0, 0] * p + J[0, 1] * q + J[0, 2] * r
    jw1 = J[1, 0] * p + J[1, 1] * q + J[1, 2] * r
    jw2 = J[2, 0] * p + J[2, 1] * q + J[2, 2] * r
    m0 = u[1] - (q * jw2 - r * jw1)
    m1 = u[2] - (r * jw0 - p * jw2)
    m2 = u[3] - (p * jw1 - q * jw0)
    for i in range(3):
        out[9 + i] = Jinv[i, 0] * m0 + Jinv[i, 1] * m1 + Jinv[i, 2] * m2


@njit(cache=True, error_model="numpy")
def step(
    x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, h: float, out: F64, work: F64
) -> None:
    """Write ``out = F(x, u)`` (12,), one RK4 step of length h; ``work`` is (5, 12) scratch.

    ``out`` may alias ``x``.
    """
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    derivative(x, u, inv_mass, J, Jinv, g, k1)
    for i in range(NX):
        tmp[i] = x[i] + (0.5 * h) * k1[i]
    derivative(tmp, u, inv_mass, J, Jinv, g, k2)
    for i in range(NX):
        tmp[i] = x[i] + (0.5 * h) * k2[i]
    derivative(tmp, u, inv_mass, J, Jinv, g, k3)
    for i in range(NX):
        tmp[i] = x[i] + h * k3[i]
    derivative(tmp, u, inv_mass, J, Jinv, g, k4)
    for i in range(NX):
        out[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit(cache=True, error_model="numpy")
def _blocks(
    x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, f: F64, E: F64, P: F64,
    W: F64, bz: F64,
) -> None:  # fmt: skip
    """``f(x, u)`` (12,) and the non-zero blocks of ∂f/∂x and ∂f/∂u at (x, u).

    ``E`` (3, 5): Euler rows on columns (φ, θ, p, q, r); ``P`` (3, 3): velocity rows on
    Θ; ``W`` (3, 3): rate rows on ω; ``bz`` (3,): thrust column z_B/m. ``f`` is what
    :func:`derivative` writes (same expressions, the trigonometry shared).
    """
    cf, ct, cp = math.cos(x[3]), math.cos(x[4]), math.cos(x[5])
    sf, st, sp = math.sin(x[3]), math.sin(x[4]), math.sin(x[5])
    p, q, r = x[9], x[10], x[11]
    inv_ct = 1.0 / ct
    tt = st * inv_ct
    sec2 = inv_ct * inv_ct
    a = sf * q + cf * r
    da = cf * q - sf * r
    E[0, 0], E[0, 1], E[0, 2], E[0, 3], E[0, 4] = da * tt, a * sec2, 1.0, sf * tt, cf * tt
    E[1, 0], E[1, 1], E[1, 2], E[1, 3], E[1, 4] = -a, 0.0, 0.0, cf, -sf
    E[2, 0], E[2, 1], E[2, 2] = da * inv_ct, a * st * sec2, 0.0
    E[2, 3], E[2, 4] = sf * inv_ct, cf * inv_ct
    a_t = u[0] * inv_mass
    stcf = st * cf
    P[0, 0] = a_t * (-cp * st * sf + sp * cf)
    P[1, 0] = a_t * (-sp * st * sf - cp * cf)
    P[2, 0] = a_t * (-ct * sf)
    P[0, 1] = a_t * (cp * ct * cf)
    P[1, 1] = a_t * (sp * ct * cf)
    P[2, 1] = a_t * (-st * cf)
    P[0, 2] = a_t * (-sp * stcf + cp * sf)
    P[1, 2] = a_t * (cp * stcf + sp * sf)
    P[2, 2] = 0.0
    bz[0] = (cp * stcf + sp * sf) * inv_mass
    bz[1] = (sp * stcf - cp * sf) * inv_mass
    bz[2] = (ct * cf) * inv_mass
    f[0], f[1], f[2] = x[6], x[7], x[8]
    f[3] = p + a * st * inv_ct
    f[4] = cf * q - sf * r
    f[5] = a * inv_ct
    f[6] = a_t * (cp * stcf + sp * sf)
    f[7] = a_t * (sp * stcf - cp * sf)
    f[8] = a_t * (ct * cf) - g
    jw0 = J[0, 0] * p + J[0, 1] * q + J[0, 2] * r
    jw1 = J[1, 0] * p + J[1, 1] * q + J[1, 2] * r
    jw2 = J[2, 0] * p + J[2, 1] * q + J[2, 2] * r
    # S = hat(Jw) - hat(w) J (column j), W = J⁻¹ S
    for j in range(3):
        s0 = -(-r * J[1, j] + q * J[2, j])
        s1 = -(r * J[0, j] - p * J[2, j])
        s2 = -(-q * J[0, j] + p * J[1, j])
        if j == 0:
            s1, s2 = s1 + jw2, s2 - jw1
        elif j == 1:
            s0, s2 = s0 - jw2, s2 + jw0
        else:
            s0, s1 = s0 + jw1, s1 - jw0
        for i in range(3):
            W[i, j] = Jinv[i, 0] * s0 + Jinv[i, 1] * s1 + Jinv[i, 2] * s2
    m0 = u[1] - (q * jw2 - r * jw1)
    m1 = u[2] - (r * jw0 - p * jw2)
    m2 = u[3] - (p * jw1 - q * jw0)
    for i in range(3):
        f[9 + i] = Jinv[i, 0] * m0 + Jinv[i, 1] * m1 + Jinv[i, 2] * m2


@njit(cache=True, error_model="numpy")
def _a_times(E: F64, P: F64, W: F64, M: F64, out: F64) -> None:
    """``out = A M`` for M (12, n), using the block sparsity of A = ∂f/∂x."""
    for j in range(M.shape[1]):
        for i in range(3):
            out[i, j] = M[6 + i, j]
            out[3 + i, j] = (
                E[i, 0] * M[3, j] + E[i, 1] * M[4, j]
                + E[i, 2] * M[9, j] + E[i, 3] * M[10, j] + E[i, 4] * M[11, j]
            )  # fmt: skip
            out[6 + i, j] = P[i, 0] * M[3, j] + P[i, 1] * M[4, j] + P[i, 2] * M[5, j]
            out[9 + i, j] = W[i, 0] * M[9, j] + W[i, 1] * M[10, j] + W[i, 2] * M[11, j]


@njit(cache=True, error_model="numpy")
def _dense_ab(E: F64, P: F64, W: F64, bz: F64, Jinv: F64, out: F64) -> None:
    """``out = [A | B]`` (12, 16) from the blocks."""
    out[:, :] = 0.0
    for i in range(3):
        out[i, 6 + i] = 1.0
        out[3 + i, 3], out[3 + i, 4] = E[i, 0], E[i, 1]
        for j in range(3):
            out[3 + i, 9 + j] = E[i, 2 + j]
            out[6 + i, 3 + j] = P[i, j]
            out[9 + i, 9 + j] = W[i, j]
            out[9 + i, 13 + j] = Jinv[i, j]
        out[6 + i, 12] = bz[i]


@njit(cache=True, error_model="numpy")
def step_jacobians(
    x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, h: float, Fxu: F64, work: F64
) -> None:
    """Write ``Fxu = [F_x | F_u]`` (12, 16), the RK4 step Jacobians at (x, u).

    Args:
        x: (12,) state.
        u: (4,) wrench.
        inv_mass: 1/m.
        J: (3, 3) inertia.
        Jinv: (3, 3) its inverse.
        g: gravity, m/s².
        h: step, s.
        Fxu: (12, 16) output.
        work: (5, 12, 16) scratch.
    """
    D, M, acc = work[0], work[1], work[2]  # D_s = [d_s x | d_s u], M = [I|0] + c D, Σ D
    k, xs = work[3, 0, :NX], work[3, 1, :NX]  # stage derivative k_s and stage state
    blk = work[4]
    E, P, W, bz = blk[0:3, 0:5], blk[3:6, 0:3], blk[6:9, 0:3], blk[9, 0:3]
    for i in range(NX):
        xs[i] = x[i]
    c_prev = 0.0
    for s in range(4):
        _blocks(xs, u, inv_mass, J, Jinv, g, k, E, P, W, bz)
        if s == 0:
            _dense_ab(E, P, W, bz, Jinv, D)  # D = [A1 | B1]
            for i in range(NX):
                for j in range(16):
                    acc[i, j] = D[i, j]
        else:
            # D_s = A_s [I + c D_{s-1}] + [0 | B_s]: M = c D_{s-1} + [I | 0]
            for i in range(NX):
                for j in range(16):
                    M[i, j] = c_prev * D[i, j]
                M[i, i] += 1.0
            _a_times(E, P, W, M, D)
            for i in range(3):
                D[6 + i, 12] += bz[i]
                for j in range(3):
                    D[9 + i, 13 + j] += Jinv[i, j]
            wgt = 1.0 if s == 3 else 2.0
            for i in range(NX):
                for j in range(16):
                    acc[i, j] += wgt * D[i, j]
        c_prev = h if s == 2 else 0.5 * h
        for i in range(NX):
            xs[i] = x[i] + c_prev * k[i]
    for i in range(NX):
        for j in range(16):
            Fxu[i, j] = (h / 6.0) * acc[i, j]
        Fxu[i, i] += 1.0


__all__ = ["derivative", "step", "step_jacobians"]
