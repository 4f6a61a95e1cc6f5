r"""The dynamics curvature of the RK4 step, many directions at once (forward over reverse).

The implicit backward (:mod:`.numba_adjoint`) needs, per stage, the Hessian
:math:`\nabla^2_\nu(\lambda^\top F(\nu))` on the ten columns F depends on non-linearly
(Θ, ω and the four controls). Column by column it is the derivative of the reverse-mode
gradient :func:`.numba_model.rk4_vjp` along a direction ``d``. A complex step per column
re-runs the whole complex gradient ten times, its real part identical each time. Here the
gradient's primal (stage states, Jacobian blocks, costates) is computed once, in real
arithmetic, and the tangents of every quantity it reads are carried for all directions
together (the innermost loop runs over the directions):

* forward: :math:`\dot X_s = d_x + c_s\dot K_{s-1}`, :math:`\dot K_s = A_s\dot X_s + B_s d_u`,
  and the tangents of the blocks of :math:`A_s` (the Euler rows E, the thrust rows
  P = a_t ∂z_B/∂Θ, the rate rows W = J⁻¹S(ω)) and of the thrust column z_B/m, from their
  closed-form derivatives (E's in φ, θ and ω; z_B's second derivatives in Θ; S is linear in ω);
* reverse: :math:`\dot{\bar k}_s = c_{s+1}\dot{\bar X}_{s+1}` (λ has no tangent),
  :math:`\dot{\bar X}_s = \dot A_s^\top\bar k_s + A_s^\top\dot{\bar k}_s`, and the control
  rows :math:`\dot{\bar u} = \sum_s \dot B_s^\top\bar k_s + B_s^\top\dot{\bar k}_s`.

Same values as the complex step to rounding (the tests hold them at 1e-12), at a fraction
of the arithmetic: one real primal instead of ten complex ones.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from impc.arrays import F64
from impc.control.ilqr.numba_model import (
    BLOCK_ROWS,
    JAC_ROWS,
    NV,
    NX,
    at_times,
    blocks,
    rate_block,
)

_E, _P, _W, _BZ, _K, _XS = BLOCK_ROWS
# Rows of the tangent workspace T[s] (rows × directions): E (15), P (9), W (9), z_B/m (3), K̇ (12)
_TE, _TP, _TW, _TB, _TK = 0, 15, 24, 33, 36
T_ROWS = 48


@njit(cache=True, error_model="numpy")
def _stage_tangents(ws: F64, u: F64, inv_mass: float, J: F64, Jinv: F64, dX: F64, du: F64,
                    T: F64) -> None:  # fmt: skip
    """Tangents (rows of T, one column per direction) of stage ``ws``'s blocks and of its
    derivative K, along the state tangents ``dX`` (12, n) and control directions ``du`` (4, n)."""
    x = _XS
    cf, sf = np.cos(ws[x, 3]), np.sin(ws[x, 3])
    ct, st = np.cos(ws[x, 4]), np.sin(ws[x, 4])
    cp, sp = np.cos(ws[x, 5]), np.sin(ws[x, 5])
    q, r = ws[x, 10], ws[x, 11]
    inv_ct = 1.0 / ct
    tt = st * inv_ct
    sec2 = inv_ct * inv_ct
    a = sf * q + cf * r
    da = cf * q - sf * r
    a_t = u[0] * inv_mass
    # z_B's first (columns φ, θ, ψ) and second derivatives in Θ
    z = (cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
    zf = (-cp * st * sf + sp * cf, -sp * st * sf - cp * cf, -ct * sf)
    zt = (cp * ct * cf, sp * ct * cf, -st * cf)
    zp = (-sp * st * cf + cp * sf, cp * st * cf + sp * sf, 0.0)
    zff = (-z[0], -z[1], -z[2])
    zft = (-cp * ct * sf, -sp * ct * sf, st * sf)
    zfp = (sp * st * sf + cp * cf, -cp * st * sf + sp * cf, 0.0)
    ztt = (-cp * st * cf, -sp * st * cf, -ct * cf)
    ztp = (-sp * ct * cf, cp * ct * cf, 0.0)
    zpp = (-z[0], -z[1], 0.0)
    E, P, W, BZ = _E, _P, _W, _BZ
    Wd = np.empty((3, 3))
    for n in range(dX.shape[1]):
        f_, t_, s_ = dX[3, n], dX[4, n], dX[5, n]
        dp, dq, dr = dX[9, n], dX[10, n], dX[11, n]
        d_a = da * f_ + sf * dq + cf * dr
        d_da = -a * f_ + cf * dq - sf * dr
        d_tt = sec2 * t_
        d_ict = tt * inv_ct * t_
        d_sec2 = 2.0 * tt * sec2 * t_
        d_stsec2 = inv_ct * (1.0 + 2.0 * tt * tt) * t_
        te = (
            d_da * tt + da * d_tt, d_a * sec2 + a * d_sec2, 0.0,
            cf * f_ * tt + sf * d_tt, -sf * f_ * tt + cf * d_tt,
            -d_a, 0.0, 0.0, -sf * f_, -cf * f_,
            d_da * inv_ct + da * d_ict, d_a * st * sec2 + a * d_stsec2, 0.0,
            cf * f_ * inv_ct + sf * d_ict, -sf * f_ * inv_ct + cf * d_ict,
        )  # fmt: skip
        for k in range(15):
            T[_TE + k, n] = te[k]
        d_at = du[0, n] * inv_mass
        for i in range(3):
            T[_TP + 3 * i, n] = d_at * zf[i] + a_t * (zff[i] * f_ + zft[i] * t_ + zfp[i] * s_)
            T[_TP + 3 * i + 1, n] = d_at * zt[i] + a_t * (zft[i] * f_ + ztt[i] * t_ + ztp[i] * s_)
            T[_TP + 3 * i + 2, n] = d_at * zp[i] + a_t * (zfp[i] * f_ + ztp[i] * t_ + zpp[i] * s_)
            T[_TB + i, n] = inv_mass * (zf[i] * f_ + zt[i] * t_ + zp[i] * s_)
        # W = J⁻¹ S(ω) is linear in ω: Ẇ = J⁻¹ S(ω̇)
        rate_block(J, Jinv, dp, dq, dr, Wd)
        for i in range(3):
            for j in range(3):
                T[_TW + 3 * i + j, n] = Wd[i, j]
        # K̇ = A Ẋ + B d_u
        for i in range(3):
            T[_TK + i, n] = dX[6 + i, n]
            T[_TK + 3 + i, n] = (
                ws[E + i, 0] * f_ + ws[E + i, 1] * t_
                + ws[E + i, 2] * dp + ws[E + i, 3] * dq + ws[E + i, 4] * dr
            )  # fmt: skip
            T[_TK + 6 + i, n] = (
                ws[P + i, 0] * f_ + ws[P + i, 1] * t_ + ws[P + i, 2] * s_ + ws[BZ, i] * du[0, n]
            )
            T[_TK + 9 + i, n] = (
                ws[W + i, 0] * dp + ws[W + i, 1] * dq + ws[W + i, 2] * dr
                + Jinv[i, 0] * du[1, n] + Jinv[i, 1] * du[2, n] + Jinv[i, 2] * du[3, n]
            )  # fmt: skip


@njit(cache=True, error_model="numpy")
def rk4_curvature(
    x: F64, u: F64, lam: F64, d: F64, inv_mass: float, J: F64, Jinv: F64, g: float, h: float,
    out: F64, w: F64, T: F64, R: F64,
) -> None:  # fmt: skip
    """``out[:, n]`` = the derivative of ``∇_(x,u)(λᵀF(x, u))`` along direction ``d[:, n]``.

    Args:
        x: (12,) state, u: (4,) wrench, lam: (12,) weight.
        d: (16, n) directions in (x, u).
        inv_mass, J, Jinv, g, h: as :func:`.numba_model.step`.
        out: (16, n) out: rows 0–11 along x, 12–15 along u.
        w: (4, JAC_ROWS, 16) scratch (the primal's blocks per RK4 stage).
        T: (4, T_ROWS, n) scratch (the tangents per stage).
        R: (3, 12, n) scratch (the stage state's tangents, then the reverse pass's).
    """
    n_dir = d.shape[1]
    c_stage = (0.0, 0.5 * h, 0.5 * h, h)
    b_stage = (h / 6.0, h / 3.0, h / 3.0, h / 6.0)
    dX, du = R[0], d[NX:]
    for s in range(4):  # primal stage states and blocks, then their tangents
        for i in range(NX):
            w[s, _XS, i] = x[i]
            if s > 0:
                w[s, _XS, i] += c_stage[s] * w[s - 1, _K, i]
            for n in range(n_dir):
                dX[i, n] = d[i, n]
                if s > 0:
                    dX[i, n] += c_stage[s] * T[s - 1, _TK + i, n]
        blocks(u, inv_mass, J, Jinv, g, w[s])
        _stage_tangents(w[s], u, inv_mass, J, Jinv, dX, du, T[s])
    kb = np.empty(NX)
    xs = np.zeros(NX)
    dkb, dxs = R[1], R[2]
    dxs[:, :] = 0.0
    out[:, :] = 0.0
    for s in range(3, -1, -1):
        ws, ts = w[s], T[s]
        for i in range(NX):
            kb[i] = b_stage[s] * lam[i]
            if s < 3:
                kb[i] += c_stage[s + 1] * xs[i]
            xs[i] = 0.0
            for n in range(n_dir):
                dkb[i, n] = c_stage[s + 1] * dxs[i, n] if s < 3 else 0.0
                dxs[i, n] = 0.0
        at_times(ws, kb, xs)  # X̄_s = A_sᵀ k̄_s
        for i in range(3):  # its tangent, Ȧᵀ k̄ + Aᵀ k̄̇
            ke, kp, kw = kb[3 + i], kb[6 + i], kb[9 + i]
            for n in range(n_dir):
                dke, dkp, dkw = dkb[3 + i, n], dkb[6 + i, n], dkb[9 + i, n]
                dxs[6 + i, n] += dkb[i, n]
                dxs[3, n] += ts[_TE + 5 * i, n] * ke + ws[_E + i, 0] * dke
                dxs[4, n] += ts[_TE + 5 * i + 1, n] * ke + ws[_E + i, 1] * dke
                for j in range(3):
                    dxs[9 + j, n] += (
                        ts[_TE + 5 * i + 2 + j, n] * ke + ws[_E + i, 2 + j] * dke
                        + ts[_TW + 3 * i + j, n] * kw + ws[_W + i, j] * dkw
                    )  # fmt: skip
                    dxs[3 + j, n] += ts[_TP + 3 * i + j, n] * kp + ws[_P + i, j] * dkp
        for n in range(n_dir):  # the control rows: Ḃᵀ k̄ + Bᵀ k̄̇ (J⁻¹ has no tangent)
            out[NX, n] += (
                ts[_TB, n] * kb[6] + ts[_TB + 1, n] * kb[7] + ts[_TB + 2, n] * kb[8]
                + ws[_BZ, 0] * dkb[6, n] + ws[_BZ, 1] * dkb[7, n] + ws[_BZ, 2] * dkb[8, n]
            )  # fmt: skip
            for j in range(3):
                out[NX + 1 + j, n] += (
                    Jinv[0, j] * dkb[9, n] + Jinv[1, j] * dkb[10, n] + Jinv[2, j] * dkb[11, n]
                )
            for i in range(NX):
                out[i, n] += dxs[i, n]


@njit(cache=True)
def workspaces(n_dir: int) -> tuple[F64, F64, F64]:
    """Scratch ``(w, T, R)`` for :func:`rk4_curvature` with ``n_dir`` directions."""
    return np.empty((4, JAC_ROWS, NV)), np.empty((4, T_ROWS, n_dir)), np.empty((3, NX, n_dir))


__all__ = ["rk4_curvature", "workspaces"]
