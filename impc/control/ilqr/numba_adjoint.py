r"""The implicit (KKT adjoint) backward of :mod:`impc.control.gradients` as numba kernels.

The same mathematics as :func:`impc.control.gradients.implicit_vjp` (the torch reference,
held to it by the tests to 1e-10), one problem per kernel call, batched like the forward
(``prange`` over the problems from ``PARALLEL_MIN_BATCH``):

1. ``[F_x | F_v]`` along the solution (:func:`.numba_backend.linearise_path`), the costates
   :math:`\lambda_N = \nabla\ell_N`, :math:`\lambda_k = \nabla_x\ell_k + F_x^\top\lambda_{k+1}`;
2. with ``exact_hessian`` the dynamics curvature
   :math:`\nabla^2_\nu(\lambda_{k+1}^\top F(\nu_k))` on the ten directions F depends on
   non-linearly (Θ, ω, the four controls; position and velocity columns are zero), all ten
   at once by forward-over-reverse differentiation of :func:`.numba_model.rk4_vjp`
   (:func:`.numba_curvature.rk4_curvature`): exact to rounding, no step size to tune;
3. the adjoint LQR with the clamped set fixed (:func:`.numba_riccati.lqr_fixed_side`),
   the forward sweep for :math:`(\delta x, \delta v)` and the backward one for
   :math:`\delta\lambda`;
4. :math:`w^\top\partial R/\partial\theta` for mass and inertia: the θ-gradient of
   :math:`\lambda_{k+1}^\top F_\nu\delta\nu_k + \delta\lambda_{k+1}^\top F(\nu_k)`, one
   complex-step of :func:`.numba_model.rk4_vjp` per stage (direction δν, weight
   λ + iε δλ).

The cost fields' terms are linear in the data and are written out in torch
(:func:`implicit_vjp_numba`); ``x_init``'s gradient is :math:`\delta\lambda_0`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import torch
from numba import njit, prange
from torch import Tensor

from impc.arrays import F64, I8, Mask
from impc.control.ilqr.numba_backend import (
    PARALLEL_MIN_BATCH,
    KernelSolution,
    Packed,
    compact_problem,
    linearise_path,
    problem_arrays,
)
from impc.control.ilqr.numba_curvature import rk4_curvature, workspaces
from impc.control.ilqr.numba_model import JAC_ROWS, rk4_vjp
from impc.control.ilqr.numba_riccati import WORK_ROWS, lqr_fixed_side
from impc.control.memo import LastCall
from impc.control.problem import OCPData, OCPStatic, Problem

NX, NU, NV = 12, 4, 16
_inverse = LastCall(torch.linalg.inv)  # M⁻¹: the same mixer at every backward
EPS_CS = 1e-30  # complex step: Im f(x + iε d) / ε = f'(x) d to rounding
_LIVE = (3, 4, 5, 9, 10, 11, 12, 13, 14, 15)  # ν columns F depends on non-linearly
Body = tuple[float, F64, F64, float, float]
C128 = npt.NDArray[np.complex128]


@njit(cache=True, error_model="numpy")
def _cs_vjp(
    x: F64, u: F64, dx: F64, du: F64, lam: F64, dlam: F64, body: Body, G: C128, W: C128,
    zx: C128, zu: C128, zl: C128, params: bool,
) -> None:  # fmt: skip
    """:func:`rk4_vjp` at ``(x + iε dx, u + iε du)`` with weight ``λ + iε δλ`` into G (complex)."""
    inv_mass, J, Jinv, g, h = body
    for i in range(NX):
        zx[i] = complex(x[i], EPS_CS * dx[i])
        zl[i] = complex(lam[i], EPS_CS * dlam[i])
    for i in range(NU):
        zu[i] = complex(u[i], EPS_CS * du[i])
    rk4_vjp(zx, zu, zl, inv_mass, J, Jinv, g, h, G, W, params)


@njit(cache=True, error_model="numpy")
def _copy_weights(C: F64, H: F64) -> None:
    """``H[t] = C[t]`` (C is (N, 16, 16), or (1, 16, 16) for every stage)."""
    ts = 1 if C.shape[0] > 1 else 0
    for t in range(H.shape[0]):
        for i in range(NV):
            for j in range(NV):
                H[t, i, j] = C[t * ts, i, j]


@njit(cache=True, error_model="numpy")
def adjoint_one(
    x: F64, v: F64, side: I8, C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64,
    mix: F64, body: Body, grad_x: F64, grad_v: F64, exact: bool, Fxv: F64, fresh: bool,
    dnu: F64, dlam: F64, theta: F64,
) -> bool:  # fmt: skip
    """The implicit backward of one problem (module docstring).

    Args:
        x: (N+1, 12), v: (N, 4), side: (N, 4) the solution and its clamped set.
        C: (N|1, 16, 16), c: (N, 16), nu_ref: (N, 16), C_N: (12, 12), c_N, x_ref_N: (12,).
        mix: (4, 4) M; body: (1/m, J, J⁻¹, g, dt).
        grad_x: (N+1, 12), grad_v: (N, 4) incoming gradients.
        exact: add the dynamics curvature to the adjoint LQR's Hessians.
        Fxv: (N, 12, 16) ``[F_x | F_v]`` along (x, v) where ``fresh`` (the solve's last
            linearisation), else scratch that this writes it into.
        dnu: (N+1, 16) out: ``[δx_k; δv_k]`` (row N: δx_N, zeros).
        dlam: (N+1, 12) out: δλ_0..δλ_N.
        theta: (10,) out: ``w^T ∂R/∂θ`` for m and J (row-major).

    Returns:
        False where the adjoint LQR's Q_vv was not positive definite on the free set (the
        outputs are then NaN). With ``exact``, away from a minimum the curvature can make it
        indefinite; the problem's adjoint then drops the curvature (Gauss–Newton, as with
        ``exact`` False), which always has a solution.
    """
    N = v.shape[0]
    ts = 1 if C.shape[0] > 1 else 0
    u = np.empty((N, NU))
    if not fresh:
        linearise_path(x, v, mix, body, Fxv, np.empty((NX, NV)), u[0], np.empty((JAC_ROWS, NV)))
    for t in range(N):
        for i in range(NU):
            u[t, i] = (
                mix[i, 0] * v[t, 0]
                + mix[i, 1] * v[t, 1]
                + mix[i, 2] * v[t, 2]
                + mix[i, 3] * v[t, 3]
            )
    # stage gradients ∇ℓ_k (rows of gs) and the costates λ_1..λ_N (lam[t] = λ_{t+1})
    gs = np.empty((N, NV))
    d = np.empty(NV)
    for t in range(N):
        for i in range(NX):
            d[i] = x[t, i] - nu_ref[t, i]
        for i in range(NU):
            d[NX + i] = v[t, i] - nu_ref[t, NX + i]
        for i in range(NV):
            s = 0.0
            for j in range(NV):
                s += C[t * ts, i, j] * d[j]
            gs[t, i] = s + c[t, i]
    lam = np.empty((N, NX))
    for i in range(NX):
        s = 0.0
        for j in range(NX):
            s += C_N[i, j] * (x[N, j] - x_ref_N[j])
        lam[N - 1, i] = s + c_N[i]
    for t in range(N - 1, 0, -1):
        for i in range(NX):
            s = 0.0
            for r in range(NX):
                s += Fxv[t, r, i] * lam[t, r]
            lam[t - 1, i] = gs[t, i] + s
    H = np.empty((N, NV, NV))
    _copy_weights(C, H)
    G = np.empty((6, NX), dtype=np.complex128)
    W = np.empty((4, JAC_ROWS, NV), dtype=np.complex128)
    zx = np.empty(NX, dtype=np.complex128)
    zu = np.empty(NU, dtype=np.complex128)
    zl = np.empty(NX, dtype=np.complex128)
    eu = np.zeros(NU)
    if exact:  # the columns _LIVE of ∇²(λᵀF) at every stage, all ten at once
        inv_mass, J, Jinv, g, h = body
        n_live = len(_LIVE)
        dirs = np.zeros((NV, n_live))
        for n in range(n_live):
            j = _LIVE[n]
            if j < NX:
                dirs[j, n] = 1.0
            else:
                for i in range(NU):
                    dirs[NX + i, n] = mix[i, j - NX]
        curv = np.empty((NV, n_live))
        cw, cT, cR = workspaces(n_live)
        for t in range(N):
            rk4_curvature(x[t], u[t], lam[t], dirs, inv_mass, J, Jinv, g, h, curv, cw, cT, cR)
            for n in range(n_live):
                j = _LIVE[n]
                for i in range(NX):
                    H[t, i, j] += curv[i, n]
                for i in range(NU):
                    s = 0.0
                    for r in range(NU):
                        s += mix[r, i] * curv[NX + r, n]
                    H[t, NX + i, j] += s
    gin = np.empty((N, NV))
    for t in range(N):
        for i in range(NX):
            gin[t, i] = grad_x[t, i]
        for i in range(NU):
            gin[t, NX + i] = grad_v[t, i]
    K = np.empty((N, NU, NX))
    k = np.empty((N, NU))
    w = np.empty((WORK_ROWS, NV))
    free = np.ones(NU, dtype=np.bool_)
    ok = lqr_fixed_side(H, gin, C_N, grad_x[N], Fxv, side, K, k, w, free)
    if not ok and exact:  # indefinite on the free controls: this problem's Gauss–Newton adjoint
        _copy_weights(C, H)
        ok = lqr_fixed_side(H, gin, C_N, grad_x[N], Fxv, side, K, k, w, free)
    if not ok:  # no gradient at this point: NaN, never gains left uninitialised
        dnu[:, :] = np.nan
        dlam[:, :] = np.nan
        theta[:] = np.nan
        return False
    # forward sweep: δx_0 = 0, δv_k = k_k + K_k δx_k, δx_{k+1} = F_x δx_k + F_v δv_k
    dnu[:, :] = 0.0
    for t in range(N):
        for i in range(NU):
            s = k[t, i]
            for j in range(NX):
                s += K[t, i, j] * dnu[t, j]
            dnu[t, NX + i] = s
        for i in range(NX):
            s = 0.0
            for j in range(NV):
                s += Fxv[t, i, j] * dnu[t, j]
            dnu[t + 1, i] = s
    # backward sweep: δλ_N = C_N δx_N + ∂ℓ/∂x_N, δλ_k = H_x· δν_k + ∂ℓ/∂x_k + F_xᵀ δλ_{k+1}
    for i in range(NX):
        s = 0.0
        for j in range(NX):
            s += C_N[i, j] * dnu[N, j]
        dlam[N, i] = s + grad_x[N, i]
    for t in range(N - 1, -1, -1):
        for i in range(NX):
            s = 0.0
            for j in range(NV):
                s += H[t, i, j] * dnu[t, j]
            s2 = 0.0
            for r in range(NX):
                s2 += Fxv[t, r, i] * dlam[t + 1, r]
            dlam[t, i] = (s + gin[t, i]) + s2
    # θ-gradient of Σ λ_{k+1}ᵀ F_ν δν_k + δλ_{k+1}ᵀ F(ν_k)
    theta[:] = 0.0
    for t in range(N):
        for i in range(NU):
            eu[i] = (
                mix[i, 0] * dnu[t, 12] + mix[i, 1] * dnu[t, 13] + mix[i, 2] * dnu[t, 14]
                + mix[i, 3] * dnu[t, 15]
            )  # fmt: skip
        _cs_vjp(x[t], u[t], dnu[t, :NX], eu, lam[t], dlam[t + 1], body, G, W, zx, zu, zl, True)
        theta[0] += G[1, 4].imag / EPS_CS
        for i in range(9):
            theta[1 + i] += G[2, i].imag / EPS_CS
    return True


Data = tuple[F64, F64, I8, F64, F64, F64, F64, F64, F64, F64, F64, F64, F64, Mask]
# (x, v, side, C, c, nu_ref, C_N, c_N, x_ref_N, mix, grad_x, grad_v, Fxv, fresh), batch-major
# as the solve's kernel holds them (C (B|1, N|1, 16, 16)); Fxv (B, N, 12, 16) and fresh (B,)
# are the solve's linearisations (:class:`.numba_backend.KernelSolution`), or length 0
Bodies = tuple[F64, F64, F64, float, float]
Out = tuple[F64, F64, F64, Mask]  # (dnu, dlam, theta, ok), batch-major


@njit(cache=True, error_model="numpy")
def _adjoint_problem(b: int, data: Data, bodies: Bodies, exact: bool, out: Out) -> None:
    x, v, side, C, c, nu_ref, C_N, c_N, x_ref_N, mix, grad_x, grad_v, fxv, fresh = data
    inv_mass, J, Jinv, g, h = bodies
    dnu, dlam, theta, ok = out
    bs = 1 if C.shape[0] > 1 else 0
    given = fresh.shape[0] > 0 and fresh[b]
    Fxv = fxv[b] if given else np.empty((v.shape[1], NX, NV))
    ok[b] = adjoint_one(
        x[b], v[b], side[b], C[b * bs], c[b], nu_ref[b], C_N[b], c_N[b], x_ref_N[b], mix,
        (inv_mass[b], J[b], Jinv[b], g, h), grad_x[b], grad_v[b], exact, Fxv, given,
        dnu[b], dlam[b], theta[b],
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _adjoint_serial(data: Data, bodies: Bodies, exact: bool, out: Out) -> None:
    for b in range(data[0].shape[0]):
        _adjoint_problem(b, data, bodies, exact, out)


@njit(cache=True, error_model="numpy", parallel=True)
def _adjoint_parallel(data: Data, bodies: Bodies, exact: bool, out: Out) -> None:
    for b in prange(data[0].shape[0]):
        _adjoint_problem(b, data, bodies, exact, out)


def _batch_major(t: Tensor) -> F64:
    """A time-major (T, B, ...) tensor as a batch-major numpy array (float64 or int8)."""
    out: F64 = t.detach().transpose(0, 1).contiguous().numpy()
    return out


class Solved(NamedTuple):
    """The solve's packed problem and kernel solution, which the adjoint reads as they are."""

    packed: Packed
    kernel: KernelSolution


def adjoint_arrays(
    problem: Problem, x: Tensor, v: Tensor, side: Tensor, grad_x: Tensor, grad_v: Tensor,
    exact_hessian: bool, solved: Solved | None = None,
) -> tuple[Tensor, Tensor, Tensor]:  # fmt: skip
    """Run the kernels on a batch: ``(dnu (B, N+1, 16), dlam (B, N+1, 12), theta (B, 10))``.

    ``problem`` from :func:`.numba_backend.compact_problem`; the rest time-major as in
    :func:`impc.control.gradients.implicit_vjp`. With ``solved`` (the numba solve of this
    problem that gave x, v and side) its arrays are used instead of converting the tensors
    again, and its last linearisation where it is the solution's.
    """
    N, Bn = v.shape[0], v.shape[1]
    if solved is None:
        arrays, bodies = problem_arrays(problem)
        side_b: I8 = _batch_major(side)  # type: ignore[assignment]
        sol = (_batch_major(x), _batch_major(v), side_b)
        jac = (np.empty((0, N, NX, NV)), np.zeros(0, dtype=np.bool_))
    else:
        arrays, bodies = solved.packed.data[1:8], solved.packed.bodies
        k = solved.kernel
        sol, jac = (k.x, k.v, k.side), (k.Fxv, k.fresh)
    data = (*sol, *arrays, _batch_major(grad_x), _batch_major(grad_v), *jac)
    dnu = np.empty((Bn, N + 1, NV))
    dlam = np.empty((Bn, N + 1, NX))
    theta = np.empty((Bn, 10))
    ok = np.empty(Bn, dtype=np.bool_)
    kernel = _adjoint_parallel if Bn >= PARALLEL_MIN_BATCH else _adjoint_serial
    kernel(data, bodies, bool(exact_hessian), (dnu, dlam, theta, ok))
    return torch.from_numpy(dnu), torch.from_numpy(dlam), torch.from_numpy(theta)


def implicit_vjp_numba(
    data: OCPData, static: OCPStatic, x: Tensor, v: Tensor, side: Tensor, grad_x: Tensor,
    grad_v: Tensor, exact_hessian: bool, needs: tuple[bool, ...],
    problem: Problem | None = None, solved: Solved | None = None,
) -> tuple[Tensor | None, ...]:  # fmt: skip
    r""":func:`impc.control.gradients.implicit_vjp` (same arguments, float64 CPU) in numba.

    ``problem``: the solve's :func:`.numba_backend.compact_problem` of ``data`` (built here
    when None); ``solved``: that solve's arrays (:func:`adjoint_arrays`). The kernels give
    δν, δλ and the mass/inertia terms; the cost fields' terms
    of :math:`w^\top\partial R/\partial\theta` are linear in the data and written out
    here (with :math:`a = \delta\nu`, :math:`d = \nu - \nu^{ref}`, T = blkdiag(I, M):
    ∂/∂p = T a, ∂/∂ν^{ref} = −C a, ∂/∂Q = (Ta)(Td)ᵀ + (Td)(Ta)ᵀ, likewise terminal).
    """
    N = v.shape[0]
    if problem is None:
        problem = compact_problem(data, static)
    dnu, dlam, theta = adjoint_arrays(problem, x, v, side, grad_x, grad_v, exact_hessian, solved)
    Bn = dnu.shape[0]
    a = dnu[:, :N]  # (B, N, 16)
    aN = dnu[:, N, :NX]  # (B, 12)
    M = static.mix
    out: list[Tensor | None] = [None] * len(needs)
    if needs[0]:
        out[0] = dlam[:, 0]
    if needs[1]:
        out[1] = theta[:, 0]
    if needs[2]:
        out[2] = theta[:, 1:].reshape(Bn, 3, 3)
    if needs[3] or needs[4]:
        Ta = torch.cat((a[..., :NX], a[..., NX:] @ M.mT), -1)
        out[4] = Ta if needs[4] else None
    if needs[3]:
        nu = torch.cat((x[:-1], v), -1).transpose(0, 1)
        Td_ = nu - problem.nu_ref.transpose(0, 1)
        Td = torch.cat((Td_[..., :NX], Td_[..., NX:] @ M.mT), -1)
        G = Ta.unsqueeze(-1) * Td.unsqueeze(-2)
        out[3] = G + G.mT
    if needs[5] or needs[6]:
        C = problem.C.transpose(0, 1)  # (B|1, N|1, 16, 16), symmetric
        if C.shape[0] == 1 and C.shape[1] == 1:  # one weight: one GEMM, no broadcast copy
            Ca = a @ C[0, 0]
        else:
            Ca = (C @ a.unsqueeze(-1)).squeeze(-1)
        out[5] = -Ca[..., :NX] if needs[5] else None
        out[6] = -(Ca[..., NX:] @ _inverse(M)) if needs[6] else None
    if needs[7]:
        dN = x[-1] - data.x_ref_N.detach()
        G = aN.unsqueeze(-1) * dN.unsqueeze(-2)
        out[7] = G + G.mT
    if needs[8]:
        out[8] = aN
    if needs[9]:
        out[9] = -(problem.C_N @ aN.unsqueeze(-1)).squeeze(-1)
    return tuple(out)


__all__ = ["EPS_CS", "Solved", "adjoint_arrays", "adjoint_one", "implicit_vjp_numba"]
