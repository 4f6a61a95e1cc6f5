r"""Control-limited Riccati pass and projected-Newton box QP as scalar numba kernels.

One problem at a time, the mathematics of :func:`impc.control.riccati.backward_pass` (with
bounds) and :func:`impc.control.box_qp.solve_box_qp`: same Newton point first, same warm
start, clamped-set rule, tolerance, step lengths and Armijo constant. Matrix products are
written as row updates over contiguous scratch (``out[i, :] += a * M[r, :]``), which keeps
each entry's sum in index order and lets LLVM vectorise the inner loop; zero factors of the
sparse step Jacobian are skipped (adding an exact zero changes nothing).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from impc.control.box_qp import _ARMIJO as QP_ARMIJO

F64 = npt.NDArray[np.float64]
I8 = npt.NDArray[np.int8]
NX, NU, NV = 12, 4, 16
QP_MAX_ITERATIONS = 30  # the defaults of box_qp.solve_box_qp, as riccati.backward_pass uses it
QP_TOL = 1e-12
SCRATCH_SIZE = 1024


@njit(cache=True, error_model="numpy")
def nanmax(a: float, b: float) -> float:
    """``max(a, b)`` that propagates NaN like ``torch.amax``."""
    return a if (a >= b or a != a) else b


@njit(cache=True, error_model="numpy")
def _chol4(A: F64, L: F64) -> bool:
    """Cholesky ``A = L Lᵀ`` of a 4×4 matrix; False when a pivot is not positive."""
    for j in range(NU):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, NU):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _chol_solve4(L: F64, b: F64, out: F64) -> None:
    """``out = (L Lᵀ)⁻¹ b`` for one 4-vector (out may alias b)."""
    y0 = b[0] / L[0, 0]
    y1 = (b[1] - L[1, 0] * y0) / L[1, 1]
    y2 = (b[2] - L[2, 0] * y0 - L[2, 1] * y1) / L[2, 2]
    y3 = (b[3] - L[3, 0] * y0 - L[3, 1] * y1 - L[3, 2] * y2) / L[3, 3]
    out[3] = y3 / L[3, 3]
    out[2] = (y2 - L[3, 2] * out[3]) / L[2, 2]
    out[1] = (y1 - L[2, 1] * out[2] - L[3, 1] * out[3]) / L[1, 1]
    out[0] = (y0 - L[1, 0] * out[1] - L[2, 0] * out[2] - L[3, 0] * out[3]) / L[0, 0]


@njit(cache=True, error_model="numpy")
def _masked_chol(H: F64, free: npt.NDArray[np.bool_], Hm: F64, L: F64) -> bool:
    """Cholesky of ``D H D + (I − D)``, D = diag(free) (:func:`box_qp.masked_matrix`)."""
    for i in range(NU):
        for j in range(NU):
            Hm[i, j] = H[i, j] if (free[i] and free[j]) else (1.0 if i == j else 0.0)
    return _chol4(Hm, L)


@njit(cache=True, error_model="numpy")
def _qp_value(H: F64, g: F64, d: F64) -> float:
    f = 0.0
    for i in range(NU):
        hd = H[i, 0] * d[0] + H[i, 1] * d[1] + H[i, 2] * d[2] + H[i, 3] * d[3]
        f += d[i] * (0.5 * hd + g[i])
    return f


@njit(cache=True, error_model="numpy")
def _box_qp(
    H: F64, g: F64, lo: F64, hi: F64, warm: F64, use_warm: bool, d: F64, side: I8,
    steps: F64, w: F64, free: npt.NDArray[np.bool_],
) -> bool:  # fmt: skip
    """Projected-Newton box QP of :func:`box_qp.solve_box_qp` for one 4×4 problem.

    Writes the minimiser ``d`` and clamped ``side``; ``w`` is (12, 4) scratch. False when a
    Cholesky factor fails (H not positive definite on the free set).
    """
    L, Hm, grad, gfree, stp, cand = w[0:4], w[4:8], w[8], w[9], w[10], w[11]
    if not _chol4(H, L):
        return False
    for i in range(NU):
        gfree[i] = -g[i]
    _chol_solve4(L, gfree, d)
    inside = True
    for i in range(NU):
        side[i] = 0
        if not (d[i] >= lo[i] and d[i] <= hi[i]):
            inside = False
    if inside:
        return True
    scale = 0.0
    for i in range(NU):
        if use_warm:
            d[i] = warm[i]
        d[i] = min(max(d[i], lo[i]), hi[i])
        scale = nanmax(scale, abs(g[i]))
    scale = QP_TOL * (1.0 + scale)
    for _ in range(QP_MAX_ITERATIONS):
        gmax = 0.0
        for i in range(NU):
            grad[i] = H[i, 0] * d[0] + H[i, 1] * d[1] + H[i, 2] * d[2] + H[i, 3] * d[3] + g[i]
            at_lo = d[i] <= lo[i] and grad[i] > 0.0
            at_hi = d[i] >= hi[i] and grad[i] < 0.0
            free[i] = not (at_lo or at_hi)
            side[i] = 1 if at_hi else (-1 if at_lo else 0)
            gfree[i] = grad[i] if free[i] else 0.0
            gmax = nanmax(gmax, abs(gfree[i]))
        if gmax <= scale:
            break
        if not _masked_chol(H, free, Hm, L):
            return False
        _chol_solve4(L, gfree, stp)
        f0 = _qp_value(H, g, d)
        for s in range(steps.shape[0]):
            slope = 0.0
            for i in range(NU):
                cand[i] = min(max(d[i] - steps[s] * stp[i], lo[i]), hi[i])
                slope += (cand[i] - d[i]) * grad[i]
            if s == steps.shape[0] - 1 or _qp_value(H, g, cand) <= f0 + QP_ARMIJO * slope:
                break
        for i in range(NU):
            d[i] = cand[i]
    return True


@njit(cache=True, error_model="numpy")
def backward(
    C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64, lower: F64, upper: F64,
    Fxv: F64, x: F64, v: F64, reg: float, warm: F64, use_warm: bool,
    K: F64, k: F64, side: I8, qp_steps: F64, buf: F64, free: npt.NDArray[np.bool_],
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
        qp_steps: the box QP's step lengths.
        buf: (SCRATCH_SIZE,) scratch; free: (4,) scratch.

    Returns:
        ``(ok, dV1, dV2)``: False where a Q_vv + λI was not positive definite.
    """
    N = nu_ref.shape[0]
    ts = 1 if C.shape[0] > 1 else 0
    V = buf[0:144].reshape((NX, NX))
    Vu = buf[144:288].reshape((NX, NX))
    FtV = buf[288:480].reshape((NV, NX))
    Qm = buf[480:736].reshape((NV, NV))
    vv, q, dn = buf[736:748], buf[748:764], buf[764:780]
    KQ = buf[780:828].reshape((NX, NU))
    Qr = buf[828:844].reshape((NU, NU))
    lo, hi, qu, tmp = buf[844:848], buf[848:852], buf[852:856], buf[856:860]
    wq = buf[860:924].reshape((16, NU))
    for i in range(NX):
        dn[i] = x[N, i] - x_ref_N[i]
    for i in range(NX):
        s = 0.0
        for j in range(NX):
            V[i, j] = C_N[i, j]
            s += C_N[i, j] * dn[j]
        vv[i] = s + c_N[i]
    dV1, dV2 = 0.0, 0.0
    for t in range(N - 1, -1, -1):
        F = Fxv[t]
        Ct = C[t * ts]
        for i in range(NX):
            dn[i] = x[t, i] - nu_ref[t, i]
        for i in range(NU):
            dn[NX + i] = v[t, i] - nu_ref[t, NX + i]
        # q = (C d + c) + Fᵀ v'
        for i in range(NV):
            s = 0.0
            for j in range(NV):
                s += Ct[i, j] * dn[j]
            s2 = 0.0
            for r in range(NX):
                s2 += F[r, i] * vv[r]
            q[i] = (s + c[t, i]) + s2
        # FtV = Fᵀ V, Qm = C + FtV F  (row updates, zero factors skipped)
        FtV[:, :] = 0.0
        for r in range(NX):
            for i in range(NV):
                a = F[r, i]
                if a != 0.0:
                    for j in range(NX):
                        FtV[i, j] += a * V[r, j]
        for i in range(NV):
            for j in range(NV):
                Qm[i, j] = 0.0
            for r in range(NX):
                a = FtV[i, r]
                for j in range(NV):
                    Qm[i, j] += a * F[r, j]
            for j in range(NV):
                Qm[i, j] = Ct[i, j] + Qm[i, j]
        for i in range(NU):
            for j in range(NU):
                Qr[i, j] = Qm[NX + i, NX + j] + (reg if i == j else 0.0)
            lo[i] = lower[i] - v[t, i]
            hi[i] = upper[i] - v[t, i]
            qu[i] = q[NX + i]
        kt = k[t]
        st = side[t]
        if not _box_qp(Qr, qu, lo, hi, warm[t], use_warm, kt, st, qp_steps, wq, free):
            return False, dV1, dV2
        for i in range(NU):
            free[i] = st[i] == 0
        L = wq[12:16]
        if not _masked_chol(Qr, free, wq[0:4], L):
            return False, dV1, dV2
        # K = -(Q_vv + λI)_ff⁻¹ (Q_vx)_f, zero rows where clamped
        Kt = K[t]
        for j in range(NX):
            for i in range(NU):
                tmp[i] = Qm[NX + i, j] if free[i] else 0.0
            _chol_solve4(L, tmp, tmp)
            for i in range(NU):
                Kt[i, j] = -tmp[i]
        # KQ = Kᵀ Q_vv (no λ); V = Q_xx + Kᵀ Q_vv K + Kᵀ Q_vx + Q_xv K
        for i in range(NX):
            for j in range(NU):
                s = 0.0
                for r in range(NU):
                    s += Kt[r, i] * Qm[NX + r, NX + j]
                KQ[i, j] = s
        for i in range(NX):
            for j in range(NX):
                Vu[i, j] = Qm[i, j]
            for r in range(NU):
                a = KQ[i, r] + Qm[i, NX + r]
                b = Kt[r, i]
                for j in range(NX):
                    Vu[i, j] += a * Kt[r, j] + b * Qm[NX + r, j]
        for i in range(NX):
            s = q[i]
            for r in range(NU):
                s += KQ[i, r] * kt[r] + Kt[r, i] * qu[r] + Qm[i, NX + r] * kt[r]
            vv[i] = s
            for j in range(NX):
                V[i, j] = 0.5 * (Vu[i, j] + Vu[j, i])
        s1, s2 = 0.0, 0.0
        for i in range(NU):
            s1 += kt[i] * qu[i]
            s = 0.0
            for j in range(NU):
                s += Qm[NX + i, NX + j] * kt[j]
            s2 += kt[i] * s
        dV1 += s1
        dV2 += 0.5 * s2
    return True, dV1, dV2


__all__ = ["SCRATCH_SIZE", "backward", "nanmax"]
