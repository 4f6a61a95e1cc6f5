r"""The solver's RK4 quadrotor model and its Jacobians as scalar numba kernels (float64).

Same mathematics, term for term, as :mod:`impc.control.model`, the torch reference model
that these kernels are held to (tests: 1e-13):
:math:`\dot x = f(x, u)` with :math:`x = [r, \Theta, v, \omega]`, classical RK4, and the
step Jacobians by the chain rule through the four stages,

.. math::
    D_2 = A_2 [I + \tfrac h2 A_1 \mid \tfrac h2 B_1] + [0 \mid B_2],\ \dots,\quad
    [F_x \mid F_u] = [I \mid 0] + \tfrac h6 ([A_1 \mid B_1] + 2(D_2 + D_3) + D_4).

The continuous Jacobian :math:`A = \partial f/\partial x` has 36 non-zeros in four blocks
(position rows: identity on v; Euler rows: columns Θ_{φ,θ} and ω; velocity rows: columns Θ;
rate rows: columns ω), which :func:`_a_times_m` exploits; ``B`` has the thrust column
:math:`z_B/m` and :math:`J^{-1}`. Everything works on one problem; the solver loops over the
batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit, types
from numba.extending import overload

from impc.arrays import F64

NX = 12
NU = 4
NV = 16
Num = npt.NDArray[Any]  # float64, or complex128 for the complex step (rk4_vjp)


@njit(cache=True, error_model="numpy", inline="always")
def net_moment(J: Num, u: Num, p: Any, q: Any, r: Any) -> tuple[Any, Any, Any]:
    """The body moment ``τ − ω × Jω`` (3 components) for body rate (p, q, r), wrench u."""
    jw0 = J[0, 0] * p + J[0, 1] * q + J[0, 2] * r
    jw1 = J[1, 0] * p + J[1, 1] * q + J[1, 2] * r
    jw2 = J[2, 0] * p + J[2, 1] * q + J[2, 2] * r
    return u[1] - (q * jw2 - r * jw1), u[2] - (r * jw0 - p * jw2), u[3] - (p * jw1 - q * jw0)


@njit(cache=True, error_model="numpy", inline="always")
def rate_block(J: Num, Jinv: Num, p: Any, q: Any, r: Any, W: Num) -> None:
    """``W[:, :3] = J⁻¹ S``, the rate rows' block ∂ω̇/∂ω at body rate (p, q, r), with
    ``S = hat(Jω) − hat(ω) J`` (linear in ω, so it is also that block's tangent along ω̇)."""
    jw0 = J[0, 0] * p + J[0, 1] * q + J[0, 2] * r
    jw1 = J[1, 0] * p + J[1, 1] * q + J[1, 2] * r
    jw2 = J[2, 0] * p + J[2, 1] * q + J[2, 2] * r
    for j in range(3):  # column j of S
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


@njit(cache=True, error_model="numpy")
def derivative(x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, out: F64) -> None:
    """Write ``out = f(x, u)`` (12,) for one state x (12,) and wrench u (4,)."""
    cf, ct, cp = np.cos(x[3]), np.cos(x[4]), np.cos(x[5])
    sf, st, sp = np.sin(x[3]), np.sin(x[4]), np.sin(x[5])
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
    m0, m1, m2 = net_moment(J, u, p, q, r)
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


def cos_sin(a: Any) -> tuple[Any, Any]:
    """``(cos a, sin a)``; inside numba kernels, for a complex ``a`` the complex-step form.

    For ``a = r + i b`` the kernels only ever carry a complex-step perturbation (|b| ~ 1e-30
    times a derivative), where ``cosh b = 1`` and ``sinh b = b`` in float64, so
    ``cos a = cos r − i b sin r`` and ``sin a = sin r + i b cos r`` exactly to rounding: two
    real transcendentals instead of the eight of the general complex functions.
    """
    return np.cos(a), np.sin(a)


@overload(cos_sin, jit_options={"cache": True})  # type: ignore[typeddict-unknown-key]
def _cos_sin_impl(a: Any) -> Callable[[Any], tuple[Any, Any]]:
    if isinstance(a, types.Complex):

        def impl_c(a: Any) -> tuple[Any, Any]:
            c, s = math.cos(a.real), math.sin(a.real)
            return complex(c, -a.imag * s), complex(s, a.imag * c)

        return impl_c

    def impl(a: Any) -> tuple[Any, Any]:
        return np.cos(a), np.sin(a)

    return impl


# Jacobian workspace rows (16 columns): D_s, M, Σ D_s (12 rows each), then the blocks of
# ∂f/∂x (E: 3 × 5, P: 3 × 3, W: 3 × 3), z_B/m, the stage derivative and the stage state.
_D, _M, _ACC, _E, _P, _W, _BZ, _K, _XS = 0, 12, 24, 36, 39, 42, 45, 46, 47
JAC_ROWS = 48
# Columns of D_s = [d_s x | d_s u] that are not constant: position columns are zero (f does
# not depend on position) and a velocity column is the unit vector of its position row.
_LIVE = (3, 4, 5, 9, 10, 11, 12, 13, 14, 15)


@njit(cache=True, error_model="numpy")
def blocks(u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, w: F64) -> None:
    """``f(x, u)`` and the non-zero blocks of ∂f/∂x and ∂f/∂u at (x, u), x = row ``_XS``.

    Writes rows of ``w``: ``_E`` (3 × 5) Euler rows on columns (φ, θ, p, q, r); ``_P``
    (3 × 3) velocity rows on Θ; ``_W`` (3 × 3) rate rows on ω; ``_BZ`` the thrust column
    z_B/m; ``_K`` f, the same expressions as :func:`derivative` (trigonometry shared).
    """
    x = _XS
    cf, sf = cos_sin(w[x, 3])
    ct, st = cos_sin(w[x, 4])
    cp, sp = cos_sin(w[x, 5])
    p, q, r = w[x, 9], w[x, 10], w[x, 11]
    inv_ct = 1.0 / ct
    tt = st * inv_ct
    sec2 = inv_ct * inv_ct
    a = sf * q + cf * r
    da = cf * q - sf * r
    E, P = _E, _P
    w[E, 0], w[E, 1], w[E, 2], w[E, 3], w[E, 4] = da * tt, a * sec2, 1.0, sf * tt, cf * tt
    w[E + 1, 0], w[E + 1, 1], w[E + 1, 2], w[E + 1, 3], w[E + 1, 4] = -a, 0.0, 0.0, cf, -sf
    w[E + 2, 0], w[E + 2, 1], w[E + 2, 2] = da * inv_ct, a * st * sec2, 0.0
    w[E + 2, 3], w[E + 2, 4] = sf * inv_ct, cf * inv_ct
    a_t = u[0] * inv_mass
    stcf = st * cf
    w[P, 0] = a_t * (-cp * st * sf + sp * cf)
    w[P + 1, 0] = a_t * (-sp * st * sf - cp * cf)
    w[P + 2, 0] = a_t * (-ct * sf)
    w[P, 1] = a_t * (cp * ct * cf)
    w[P + 1, 1] = a_t * (sp * ct * cf)
    w[P + 2, 1] = a_t * (-st * cf)
    w[P, 2] = a_t * (-sp * stcf + cp * sf)
    w[P + 1, 2] = a_t * (cp * stcf + sp * sf)
    w[P + 2, 2] = 0.0
    w[_BZ, 0] = (cp * stcf + sp * sf) * inv_mass
    w[_BZ, 1] = (sp * stcf - cp * sf) * inv_mass
    w[_BZ, 2] = (ct * cf) * inv_mass
    f = _K
    w[f, 0], w[f, 1], w[f, 2] = w[x, 6], w[x, 7], w[x, 8]
    w[f, 3] = p + a * st * inv_ct
    w[f, 4] = cf * q - sf * r
    w[f, 5] = a * inv_ct
    w[f, 6] = a_t * (cp * stcf + sp * sf)
    w[f, 7] = a_t * (sp * stcf - cp * sf)
    w[f, 8] = a_t * (ct * cf) - g
    rate_block(J, Jinv, p, q, r, w[_W : _W + 3])
    m0, m1, m2 = net_moment(J, u, p, q, r)
    for i in range(3):
        w[f, 9 + i] = Jinv[i, 0] * m0 + Jinv[i, 1] * m1 + Jinv[i, 2] * m2


@njit(cache=True, error_model="numpy")
def _a_times_m(w: F64) -> None:
    """``D = A M`` on the live columns, A = ∂f/∂x from its blocks, M = rows ``_M``.

    Rows 0–2 of M are never read (A has no position columns).
    """
    E, P, W, M, D = _E, _P, _W, _M, _D
    for j in _LIVE:
        m3, m4, m5 = w[M + 3, j], w[M + 4, j], w[M + 5, j]
        m9, m10, m11 = w[M + 9, j], w[M + 10, j], w[M + 11, j]
        for i in range(3):
            w[D + i, j] = w[M + 6 + i, j]
            w[D + 3 + i, j] = (
                w[E + i, 0] * m3 + w[E + i, 1] * m4
                + w[E + i, 2] * m9 + w[E + i, 3] * m10 + w[E + i, 4] * m11
            )  # fmt: skip
            w[D + 6 + i, j] = w[P + i, 0] * m3 + w[P + i, 1] * m4 + w[P + i, 2] * m5
            w[D + 9 + i, j] = w[W + i, 0] * m9 + w[W + i, 1] * m10 + w[W + i, 2] * m11


@njit(cache=True, error_model="numpy")
def step_jacobians(
    x: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, g: float, h: float, Fxu: F64, w: F64
) -> None:
    """Write ``Fxu = [F_x | F_u]`` (12, 16), the RK4 step Jacobians at (x, u).

    Only the live columns of the stage Jacobians ``D_s`` are propagated; the constant
    ones give ``F_x``'s position columns (identity) and velocity columns (identity plus
    ``h`` on the position row) exactly as the dense recursion does.

    Args:
        x: (12,) state.
        u: (4,) wrench.
        inv_mass: 1/m.
        J: (3, 3) inertia.
        Jinv: (3, 3) its inverse.
        g: gravity, m/s².
        h: step, s.
        Fxu: (12, 16) output.
        w: (JAC_ROWS, 16) scratch.
    """
    D, M, ACC, XS = _D, _M, _ACC, _XS
    for i in range(NX):
        w[XS, i] = x[i]
    c_prev = 0.0
    for s in range(4):
        blocks(u, inv_mass, J, Jinv, g, w)
        if s == 0:  # D = [A1 | B1]
            for i in range(NX):
                for j in _LIVE:
                    w[D + i, j] = 0.0
            for i in range(3):
                w[D + 3 + i, 3], w[D + 3 + i, 4] = w[_E + i, 0], w[_E + i, 1]
                for j in range(3):
                    w[D + 3 + i, 9 + j] = w[_E + i, 2 + j]
                    w[D + 6 + i, 3 + j] = w[_P + i, j]
                    w[D + 9 + i, 9 + j] = w[_W + i, j]
                    w[D + 9 + i, 13 + j] = Jinv[i, j]
                w[D + 6 + i, 12] = w[_BZ, i]
            for i in range(NX):
                for j in _LIVE:
                    w[ACC + i, j] = w[D + i, j]
        else:
            # D_s = A_s [I + c D_{s-1}] + [0 | B_s]: M = c D_{s-1} + [I | 0]
            for i in range(3, NX):
                for j in _LIVE:
                    w[M + i, j] = c_prev * w[D + i, j]
                if i < 6 or i > 8:  # the velocity columns are not live
                    w[M + i, i] += 1.0
            _a_times_m(w)
            for i in range(3):
                w[D + 6 + i, 12] += w[_BZ, i]
                for j in range(3):
                    w[D + 9 + i, 13 + j] += Jinv[i, j]
            wgt = 1.0 if s == 3 else 2.0
            for i in range(NX):
                for j in _LIVE:
                    w[ACC + i, j] += wgt * w[D + i, j]
        c_prev = h if s == 2 else 0.5 * h
        for i in range(NX):
            w[XS, i] = x[i] + c_prev * w[_K, i]
    for i in range(NX):
        for j in range(NV):
            Fxu[i, j] = 0.0
        for j in _LIVE:
            Fxu[i, j] = (h / 6.0) * w[ACC + i, j]
        Fxu[i, i] += 1.0
    for i in range(3):
        Fxu[i, 6 + i] = (h / 6.0) * 6.0  # Σ of the unit velocity columns: 1 + 2 + 2 + 1


@njit(cache=True, error_model="numpy", inline="always")
def at_times(ws: Num, kb: Num, xs: Num) -> None:
    """``xs += Aᵀ kb`` (12,), A = ∂f/∂x at a stage from its blocks ``ws`` (see :func:`blocks`)."""
    for i in range(3):
        xs[6 + i] += kb[i]
        ke, kp, kw = kb[3 + i], kb[6 + i], kb[9 + i]
        xs[3] += ws[_E + i, 0] * ke
        xs[4] += ws[_E + i, 1] * ke
        for j in range(3):
            xs[9 + j] += ws[_E + i, 2 + j] * ke + ws[_W + i, j] * kw
            xs[3 + j] += ws[_P + i, j] * kp


@njit(cache=True, error_model="numpy")
def rk4_vjp(
    x: Num, u: Num, lam: Num, inv_mass: float, J: F64, Jinv: F64, g: float, h: float,
    grads: Num, w: Num, params: bool = True,
) -> None:  # fmt: skip
    """Reverse mode of :func:`step`: the gradients of ``λᵀ F(x, u; m, J)``.

    Generic in the scalar type: with complex ``x``, ``u``, ``lam`` (and ``grads``, ``w``)
    it is the complex-step derivative of these gradients (every operation is analytic),
    which :mod:`.numba_adjoint` uses for second derivatives.

    Args:
        x: (12,) state, u: (4,) wrench, lam: (12,) weight.
        inv_mass, J, Jinv, g, h: as :func:`step` (real).
        grads: (6, 12): out row 0 ``∂/∂x``, row 1 ``[∂/∂u, ∂/∂m]`` (columns 0–3, 4),
            row 2 ``∂/∂J`` (columns 0–8, row-major; J⁻¹ follows J); rows 3–5 scratch.
        w: (4, JAC_ROWS, 16) scratch, one block workspace per RK4 stage.
        params: also the gradients in m and J (rows 1, column 4, and 2; else left 0).
    """
    c_stage = (0.0, 0.5 * h, 0.5 * h, h)
    b_stage = (h / 6.0, h / 3.0, h / 3.0, h / 6.0)
    for s in range(4):  # stage states X_s and their blocks (f in row _K)
        for i in range(NX):
            w[s, _XS, i] = x[i]
            if s > 0:
                w[s, _XS, i] += c_stage[s] * w[s - 1, _K, i]
        blocks(u, inv_mass, J, Jinv, g, w[s])
    xb, ub, jb, kb, xs, mb = grads[0], grads[1], grads[2], grads[3], grads[4], grads[5]
    for i in range(NX):
        xb[i] = lam[i]
        ub[i] = 0.0
        jb[i] = 0.0
        mb[i] = 0.0  # m̄ in 0–2, (J⁻¹)̄ in 3–11
    for s in range(3, -1, -1):
        ws = w[s]
        for i in range(NX):  # k̄_s = b_s λ + c_{s+1} X̄_{s+1} (X̄_{s+1} in xs)
            kb[i] = b_stage[s] * lam[i]
            if s < 3:
                kb[i] += c_stage[s + 1] * xs[i]
            xs[i] = 0.0
        at_times(ws, kb, xs)  # X̄_s = A_sᵀ k̄_s
        # B_sᵀ k̄_s and the parameters at X_s: m (through 1/m), J⁻¹ and J
        tz = ws[_BZ, 0] * kb[6] + ws[_BZ, 1] * kb[7] + ws[_BZ, 2] * kb[8]
        ub[0] += tz
        for j in range(3):
            ub[1 + j] += Jinv[0, j] * kb[9] + Jinv[1, j] * kb[10] + Jinv[2, j] * kb[11]
        for i in range(NX):
            xb[i] += xs[i]
        if not params:
            continue
        ub[4] -= inv_mass * u[0] * tz
        p, q, r = ws[_XS, 9], ws[_XS, 10], ws[_XS, 11]
        m0, m1, m2 = net_moment(J, u, p, q, r)
        for j in range(3):
            mb[j] = Jinv[0, j] * kb[9] + Jinv[1, j] * kb[10] + Jinv[2, j] * kb[11]
            mb[3 + 3 * j] += kb[9 + j] * m0
            mb[4 + 3 * j] += kb[9 + j] * m1
            mb[5 + 3 * j] += kb[9 + j] * m2
        c0, c1, c2 = q * mb[2] - r * mb[1], r * mb[0] - p * mb[2], p * mb[1] - q * mb[0]
        for j in range(3):  # J̄ += (ω × m̄) ωᵀ
            om = ws[_XS, 9 + j]
            jb[j] += c0 * om
            jb[3 + j] += c1 * om
            jb[6 + j] += c2 * om
    if not params:
        return
    for a in range(3):  # J̄ -= J⁻ᵀ (J⁻¹)̄ J⁻ᵀ
        for b in range(3):
            for i in range(3):
                for j in range(3):
                    jb[3 * a + b] -= Jinv[i, a] * mb[3 + 3 * i + j] * Jinv[b, j]


#: Rows of :func:`blocks`'s workspace: (E, P, W, z_B/m, f, the stage state), for the
#: second-order kernels (:mod:`.numba_curvature`).
BLOCK_ROWS = (_E, _P, _W, _BZ, _K, _XS)

__all__ = [
    "BLOCK_ROWS",
    "JAC_ROWS",
    "at_times",
    "blocks",
    "derivative",
    "rate_block",
    "rk4_vjp",
    "step",
    "step_jacobians",
]
