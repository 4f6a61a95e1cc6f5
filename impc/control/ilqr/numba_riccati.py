r"""Control-limited Riccati pass and projected-Newton box QP as scalar numba kernels.

One problem at a time, the mathematics of :func:`impc.control.ilqr.riccati.backward_pass`
(with bounds) and :func:`impc.control.ilqr.box_qp.solve_box_qp`: same Newton point first,
same warm start, clamped-set rule, and the same settings (tolerance, step lengths, Armijo
constant: :class:`~impc.control.settings.ILQRConfig`).

Where the time goes, and what is exploited (the kernel runs scalar at about one multiply-add
per cycle, so fewer multiply-adds is what makes it faster): ``Fᵀ V`` skips the zero entries
of the step Jacobian; ``Q = C + Fᵀ V F`` and the value update are computed on and above the
diagonal and mirrored (both are symmetric, so V stays exactly symmetric); the position
columns of ``F_x`` are unit vectors and its velocity columns have two entries (f does not
depend on position and ṙ = v: :func:`impc.control.ilqr.numba_model.step_jacobians` writes them so,
a test checks it), so those columns of ``Fᵀ V F`` cost one or two products; the Cholesky
factors keep reciprocal pivots, so the twelve gain solves per stage multiply instead of
divide. Results agree with the torch solver to rounding (tests: 5e-14 on v).

Every intermediate lives in one (WORK_ROWS, 16) workspace ``w`` addressed by the row
constants below, which needs no array views (each view costs a reference-count update).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from impc.arrays import F64, I8, Mask
from impc.control.ilqr.numba_settings import QP_ARMIJO, QP_MAX_ITERATIONS, QP_TOL

NX, NU, NV = 12, 4, 16
# workspace rows (16 columns each): matrices first, then one row per vector
_V, _FTV, _QM, _KQ = 0, 12, 28, 44  # V (12×12); Fᵀ V (16×12); Q (16×16); Kᵀ Q_vv (12×4)
_QR, _L, _HM = 56, 60, 64  # Q_vv + λI; its Cholesky factor (1/pivots in columns 4–7); masked
_VV, _Q, _DN, _LO, _HI, _QU, _TMP = 68, 69, 70, 71, 72, 73, 74  # vectors
_GRAD, _GFREE, _STP, _CAND = 75, 76, 77, 78  # box-QP vectors
WORK_ROWS = 79


@njit(cache=True, error_model="numpy")
def nanmax(a: float, b: float) -> float:
    """``max(a, b)`` that propagates NaN like ``torch.amax``."""
    return a if (a >= b or a != a) else b


@njit(cache=True, error_model="numpy")
def _chol4(w: F64, a: int, lr: int) -> bool:
    """Cholesky ``A = L Lᵀ`` of the 4×4 at rows ``a`` into rows ``lr``; False on a bad pivot."""
    for j in range(NU):
        s = w[a + j, j]
        for k in range(j):
            s -= w[lr + j, k] * w[lr + j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        w[lr + j, j] = d
        w[lr + j, NU + j] = 1.0 / d  # reciprocal pivot: the solves multiply, not divide
        for i in range(j + 1, NU):
            t = w[a + i, j]
            for k in range(j):
                t -= w[lr + i, k] * w[lr + j, k]
            w[lr + i, j] = t * w[lr + j, NU + j]
        for i in range(j):
            w[lr + i, j] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _chol_solve4(w: F64, b: F64, rb: int, out: F64, ro: int) -> None:
    """``out[ro] = (L Lᵀ)⁻¹ b[rb]`` for one 4-vector, L at rows ``_L`` of w (may alias).

    Rows are passed as (array, row) so no view is made.
    """
    L = _L
    r0, r1, r2, r3 = w[L, 4], w[L + 1, 5], w[L + 2, 6], w[L + 3, 7]  # 1 / L_ii
    y0 = b[rb, 0] * r0
    y1 = (b[rb, 1] - w[L + 1, 0] * y0) * r1
    y2 = (b[rb, 2] - w[L + 2, 0] * y0 - w[L + 2, 1] * y1) * r2
    y3 = (b[rb, 3] - w[L + 3, 0] * y0 - w[L + 3, 1] * y1 - w[L + 3, 2] * y2) * r3
    o3 = y3 * r3
    o2 = (y2 - w[L + 3, 2] * o3) * r2
    o1 = (y1 - w[L + 2, 1] * o2 - w[L + 3, 1] * o3) * r1
    out[ro, 0] = (y0 - w[L + 1, 0] * o1 - w[L + 2, 0] * o2 - w[L + 3, 0] * o3) * r0
    out[ro, 1], out[ro, 2], out[ro, 3] = o1, o2, o3


@njit(cache=True, error_model="numpy")
def _masked_chol(w: F64, free: Mask) -> bool:
    """Factor ``D H D + (I − D)`` (H = rows ``_QR``, D = diag(free)) into rows ``_L``.

    The masked matrix is :func:`box_qp.masked_matrix`.
    """
    for i in range(NU):
        for j in range(NU):
            w[_HM + i, j] = w[_QR + i, j] if (free[i] and free[j]) else (1.0 if i == j else 0.0)
    return _chol4(w, _HM, _L)


@njit(cache=True, error_model="numpy")
def _qp_value(w: F64, d: F64, r: int) -> float:
    """``½ dᵀ H d + gᵀ d`` for d = ``d[r]``, H = rows ``_QR``, g = row ``_QU`` of w."""
    f = 0.0
    for i in range(NU):
        h = _QR + i
        hd = w[h, 0] * d[r, 0] + w[h, 1] * d[r, 1] + w[h, 2] * d[r, 2] + w[h, 3] * d[r, 3]
        f += d[r, i] * (0.5 * hd + w[_QU, i])
    return f


@njit(cache=True, error_model="numpy")
def _box_qp(
    w: F64, warm: F64, use_warm: bool, d: F64, side: I8, t: int, settings: F64, steps: F64,
    free: Mask,
) -> bool:  # fmt: skip
    """Projected-Newton box QP of :func:`box_qp.solve_box_qp` for one 4×4 problem.

    H, g, lower and upper bounds are rows ``_QR``, ``_QU``, ``_LO``, ``_HI`` of ``w``.
    Writes the minimiser ``d[t]`` and clamped set ``side[t]``, from the warm start
    ``warm[t]``. False when a Cholesky factor fails (H not positive definite on the free
    set). ``settings`` and ``steps``: :func:`numba_settings.pack_settings`.
    """
    if not _chol4(w, _QR, _L):
        return False
    for i in range(NU):
        w[_GFREE, i] = -w[_QU, i]
    _chol_solve4(w, w, _GFREE, d, t)
    inside = True
    for i in range(NU):
        side[t, i] = 0
        if not (d[t, i] >= w[_LO, i] and d[t, i] <= w[_HI, i]):
            inside = False
    if inside:
        return True
    scale = 0.0
    for i in range(NU):
        if use_warm:
            d[t, i] = warm[t, i]
        d[t, i] = min(max(d[t, i], w[_LO, i]), w[_HI, i])
        scale = nanmax(scale, abs(w[_QU, i]))
    scale = settings[QP_TOL] * (1.0 + scale)
    armijo = settings[QP_ARMIJO]
    for _ in range(int(settings[QP_MAX_ITERATIONS])):
        gmax = 0.0
        for i in range(NU):
            h = _QR + i
            grad = (
                w[h, 0] * d[t, 0] + w[h, 1] * d[t, 1] + w[h, 2] * d[t, 2] + w[h, 3] * d[t, 3]
                + w[_QU, i]
            )  # fmt: skip
            w[_GRAD, i] = grad
            at_lo = d[t, i] <= w[_LO, i] and grad > 0.0
            at_hi = d[t, i] >= w[_HI, i] and grad < 0.0
            free[i] = not (at_lo or at_hi)
            side[t, i] = 1 if at_hi else (-1 if at_lo else 0)
            w[_GFREE, i] = grad if free[i] else 0.0
            gmax = nanmax(gmax, abs(w[_GFREE, i]))
        if gmax <= scale:
            break
        if not _masked_chol(w, free):
            return False
        _chol_solve4(w, w, _GFREE, w, _STP)
        f0 = _qp_value(w, d, t)
        for s in range(steps.shape[0]):
            slope = 0.0
            for i in range(NU):
                ci = min(max(d[t, i] - steps[s] * w[_STP, i], w[_LO, i]), w[_HI, i])
                w[_CAND, i] = ci
                slope += (ci - d[t, i]) * w[_GRAD, i]
            if s == steps.shape[0] - 1 or _qp_value(w, w, _CAND) <= f0 + armijo * slope:
                break
        for i in range(NU):
            d[t, i] = w[_CAND, i]
    return True


@njit(cache=True, error_model="numpy")
def _stage_q(C: F64, tc: int, c: F64, Fxv: F64, t: int, w: F64) -> None:
    """``q = (C d + c) + Fᵀ v'`` (row ``_Q``) and ``Q = C + Fᵀ V F`` (rows ``_QM``) at stage t.

    ``d`` is row ``_DN``, ``v'`` row ``_VV`` and V rows ``_V`` of w; C is ``C[tc]``.
    """
    for i in range(NV):
        s = 0.0
        for j in range(NV):
            s += C[tc, i, j] * w[_DN, j]
        s2 = 0.0
        for r in range(NX):
            s2 += Fxv[t, r, i] * w[_VV, r]
        w[_Q, i] = (s + c[t, i]) + s2
    # Fᵀ V: row updates, zero factors skipped
    for i in range(NV):
        for j in range(NX):
            w[_FTV + i, j] = 0.0
    for r in range(NX):
        for i in range(NV):
            a = Fxv[t, r, i]
            if a != 0.0:
                for j in range(NX):
                    w[_FTV + i, j] += a * w[_V + r, j]
    # Fᵀ V F on and above the diagonal, mirrored; a position column of F is a unit vector
    # and a velocity column has two entries (module docstring), the others are full
    for j in range(NV):
        for i in range(j + 1):
            if j < 3:
                s = w[_FTV + i, j] * Fxv[t, j, j]
            elif 6 <= j < 9:
                s = w[_FTV + i, j - 6] * Fxv[t, j - 6, j] + w[_FTV + i, j] * Fxv[t, j, j]
            else:
                s = 0.0
                for r in range(NX):
                    s += w[_FTV + i, r] * Fxv[t, r, j]
            w[_QM + i, j] = s
            w[_QM + j, i] = s
    for i in range(NV):
        for j in range(NV):
            w[_QM + i, j] = C[tc, i, j] + w[_QM + i, j]


@njit(cache=True, error_model="numpy")
def _stage_value(K: F64, k: F64, t: int, w: F64) -> tuple[float, float]:
    """Value update ``V = Q_xx + Kᵀ Q_vv K + Kᵀ Q_vx + Q_xv K`` (symmetric), and ``v``.

    Returns this stage's ``(kᵀ q_v, kᵀ Q_vv k)``, the terms of the expected decrease.
    """
    Q = _QM
    for i in range(NX):
        for j in range(NU):
            s = 0.0
            for r in range(NU):
                s += K[t, r, i] * w[Q + NX + r, NX + j]
            w[_KQ + i, j] = s
    # on and above the diagonal, mirrored: Kᵀ Q_vv K + (Kᵀ Q_vx + its transpose)
    for i in range(NX):
        for j in range(i, NX):
            s = w[Q + i, j]
            for r in range(NU):
                s += w[_KQ + i, r] * K[t, r, j] + (
                    K[t, r, i] * w[Q + NX + r, j] + K[t, r, j] * w[Q + NX + r, i]
                )
            w[_V + i, j] = s
            w[_V + j, i] = s
    for i in range(NX):
        s = w[_Q, i]
        for r in range(NU):
            s += w[_KQ + i, r] * k[t, r] + K[t, r, i] * w[_QU, r] + w[Q + i, NX + r] * k[t, r]
        w[_VV, i] = s
    s1, s2 = 0.0, 0.0
    for i in range(NU):
        s1 += k[t, i] * w[_QU, i]
        s = 0.0
        for j in range(NU):
            s += w[Q + NX + i, NX + j] * k[t, j]
        s2 += k[t, i] * s
    return s1, s2


@njit(cache=True, error_model="numpy")
def _feedback(w: F64, K: F64, t: int, free: Mask) -> bool:
    """``K[t] = -(Q_vv + λI)_ff⁻¹ (Q_vx)_f``, zero rows where clamped (H = rows ``_QR``).

    Leaves the masked factor in rows ``_L``; False where it fails.
    """
    if not _masked_chol(w, free):
        return False
    for j in range(NX):
        for i in range(NU):
            w[_TMP, i] = w[_QM + NX + i, j] if free[i] else 0.0
        _chol_solve4(w, w, _TMP, w, _TMP)
        for i in range(NU):
            K[t, i, j] = -w[_TMP, i]
    return True


@njit(cache=True, error_model="numpy")
def backward(
    C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64, lower: F64, upper: F64,
    Fxv: F64, x: F64, v: F64, reg: float, warm: F64, use_warm: bool,
    K: F64, k: F64, side: I8, settings: F64, qp_steps: F64, w: F64, free: Mask,
) -> tuple[bool, float, float]:  # fmt: skip
    """Riccati pass of :func:`riccati.backward_pass` with a box QP per stage.

    Args:
        C: (N, 16, 16) stage Hessians (or (1, 16, 16): one for every stage), c: (N, 16),
            nu_ref: (N, 16).
        C_N: (12, 12), c_N: (12,), x_ref_N: (12,) terminal data.
        lower: (4,), upper: (4,) box on v.
        Fxv: (N, 12, 16) ``[F_x | F_v]`` along (x, v).
        x: (N+1, 12), v: (N, 4) nominal trajectory.
        reg: λ added to Q_vv for the step.
        warm: (N, 4) QP warm start (used when ``use_warm``).
        K: (N, 4, 12) out, k: (N, 4) out, side: (N, 4) out.
        settings: packed solver settings, qp_steps: the box QP's step lengths
            (:func:`numba_settings.pack_settings`).
        w: (WORK_ROWS, 16) scratch; free: (4,) scratch.

    Returns:
        ``(ok, dV1, dV2)``: False where a Q_vv + λI was not positive definite.
    """
    N = nu_ref.shape[0]
    ts = 1 if C.shape[0] > 1 else 0
    for i in range(NX):
        w[_DN, i] = x[N, i] - x_ref_N[i]
    for i in range(NX):
        s = 0.0
        for j in range(NX):
            w[_V + i, j] = C_N[i, j]
            s += C_N[i, j] * w[_DN, j]
        w[_VV, i] = s + c_N[i]
    dV1, dV2 = 0.0, 0.0
    for t in range(N - 1, -1, -1):
        for i in range(NX):
            w[_DN, i] = x[t, i] - nu_ref[t, i]
        for i in range(NU):
            w[_DN, NX + i] = v[t, i] - nu_ref[t, NX + i]
        _stage_q(C, t * ts, c, Fxv, t, w)
        for i in range(NU):
            for j in range(NU):
                w[_QR + i, j] = w[_QM + NX + i, NX + j] + (reg if i == j else 0.0)
            w[_LO, i] = lower[i] - v[t, i]
            w[_HI, i] = upper[i] - v[t, i]
            w[_QU, i] = w[_Q, NX + i]
        if not _box_qp(w, warm, use_warm, k, side, t, settings, qp_steps, free):
            return False, dV1, dV2
        for i in range(NU):
            free[i] = side[t, i] == 0
        if not _feedback(w, K, t, free):
            return False, dV1, dV2
        s1, s2 = _stage_value(K, k, t, w)
        dV1 += s1
        dV2 += 0.5 * s2
    return True, dV1, dV2


@njit(cache=True, error_model="numpy")
def lqr_fixed_side(
    H: F64, g: F64, H_N: F64, g_N: F64, Fxv: F64, side: I8, K: F64, k: F64, w: F64,
    free: Mask,
) -> bool:  # fmt: skip
    """:func:`riccati.backward_pass` with a given clamped set (target 0, no λ): an LQR.

    Args:
        H: (N, 16, 16) stage Hessians, g: (N, 16) stage gradients.
        H_N: (12, 12), g_N: (12,) terminal Hessian and gradient.
        Fxv: (N, 12, 16) ``[F_x | F_v]``.
        side: (N, 4) clamped set (those controls' steps are 0).
        K: (N, 4, 12) out, k: (N, 4) out.
        w: (WORK_ROWS, 16) scratch; free: (4,) scratch.

    Returns:
        False where a free block of Q_vv was not positive definite.
    """
    N = g.shape[0]
    for i in range(NX):
        for j in range(NX):
            w[_V + i, j] = H_N[i, j]
        w[_VV, i] = g_N[i]
    for i in range(NV):
        w[_DN, i] = 0.0
    for t in range(N - 1, -1, -1):
        _stage_q(H, t, g, Fxv, t, w)
        for i in range(NU):
            for j in range(NU):
                w[_QR + i, j] = w[_QM + NX + i, NX + j]
            w[_QU, i] = w[_Q, NX + i]
            free[i] = side[t, i] == 0
        if not _feedback(w, K, t, free):
            return False
        for i in range(NU):
            w[_TMP, i] = w[_QU, i] if free[i] else 0.0
        _chol_solve4(w, w, _TMP, w, _TMP)
        for i in range(NU):
            k[t, i] = -w[_TMP, i] if free[i] else 0.0
        _stage_value(K, k, t, w)
    return True


__all__ = ["WORK_ROWS", "backward", "lqr_fixed_side", "nanmax"]
