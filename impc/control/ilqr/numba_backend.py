r"""Box-constrained iLQR of :func:`.torch_backend.solve` as one numba kernel (float64, CPU).

The same algorithm step for step: RK4 model and analytic Jacobians (:mod:`.numba_model`),
the control-limited Riccati pass with the projected-Newton box QP of :mod:`.box_qp` (same
warm start, clamped-set rule and settings, packed by :func:`.numba_settings.pack_settings`),
feedback on the free set, Levenberg–Marquardt λ schedule, line search α = 1 then the
fallback list with the same Armijo test, the per-problem convergence test and iteration cap.
The torch solver spends its time in per-op overhead at small batch; here each problem is
solved independently with scratch of its own — on numba's threads (``prange``) for batches
of ``PARALLEL_MIN_BATCH`` or more, one after the other below — so a problem solved in a
batch equals it solved alone, bit for bit, on any thread.

Where it differs from the torch solver (never in converged operation) is listed once, in
:data:`impc.control.ilqr.backend.DIFFERENCES`.

Only the solve phase lives here (its arguments are packed by :mod:`.numba_pack`); after it
``ImplicitMPC`` differentiates by the numba adjoint of :mod:`.numba_adjoint` (the torch one
of :mod:`impc.control.gradients` is its reference), from the arrays :func:`run_kernel`
returns.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import torch
from numba import njit, prange
from torch import Tensor

from impc.arrays import F64, I8
from impc.control.ilqr import numba_settings as ks
from impc.control.ilqr.numba_model import JAC_ROWS, step, step_jacobians
from impc.control.ilqr.numba_pack import (
    Bodies,
    Data,
    KernelSolution,
    Packed,
    Params,
    compact_problem,
    pack,
    problem_arrays,
)
from impc.control.ilqr.numba_riccati import WORK_ROWS, backward, nanmax
from impc.control.ilqr.result import SolveResult
from impc.control.problem import OCPData, OCPStatic, Problem
from impc.control.settings import ILQRConfig

NX, NU, NV = 12, 4, 16
Body = tuple[float, F64, F64, float, float]  # (1/m, J, J⁻¹, g, dt)
Out = tuple[
    F64, F64, I8, F64, npt.NDArray[np.bool_], npt.NDArray[np.int64], F64, npt.NDArray[np.bool_]
]
# (x, v, side, cost, converged, iterations, Fxv, fresh): Fxv (B, N, 12, 16) and fresh (B,)
# are kept for the adjoint (:class:`KernelSolution`), or have length 0 along B
# Smallest batch solved on several threads: below it, waking the threads (tens of µs,
# far more on a loaded machine) costs more than they save. Warm closed-loop calls on 2 idle
# cores (2026-12-21): B = 2 serial 0.92 ms vs threaded 0.85; B = 4 1.62 vs 1.12-1.32 (the
# on-policy rounds fly 4); B = 8 3.58 vs 1.94-2.20.
PARALLEL_MIN_BATCH = 4


@njit(cache=True, error_model="numpy")
def _cost(
    C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64, x: F64, v: F64, d: F64
) -> float:
    """Objective of :func:`problem.total_cost` for x (N+1, 12), v (N, 4); d (16,) scratch.

    ``C`` is (N, 16, 16) or (1, 16, 16) (one matrix for every stage).
    """
    N = nu_ref.shape[0]
    ts = 1 if C.shape[0] > 1 else 0
    total = 0.0
    for t in range(N):
        for i in range(NX):
            d[i] = x[t, i] - nu_ref[t, i]
        for i in range(NU):
            d[NX + i] = v[t, i] - nu_ref[t, NX + i]
        s = 0.0
        for i in range(NV):
            cd = 0.0
            for j in range(NV):
                cd += C[t * ts, i, j] * d[j]
            s += d[i] * (0.5 * cd + c[t, i])
        total += s
    for i in range(NX):
        d[i] = x[N, i] - x_ref_N[i]
    s = 0.0
    for i in range(NX):
        cd = 0.0
        for j in range(NX):
            cd += C_N[i, j] * d[j]
        s += d[i] * (0.5 * cd + c_N[i])
    return total + s


@njit(cache=True, error_model="numpy")
def _wrench(mix: F64, vt: F64, u: F64) -> None:
    for i in range(NU):
        u[i] = mix[i, 0] * vt[0] + mix[i, 1] * vt[1] + mix[i, 2] * vt[2] + mix[i, 3] * vt[3]


@njit(cache=True, error_model="numpy")
def _rollout(
    x_init: F64, x_bar: F64, v_bar: F64, K: F64, k: F64, alpha: float, closed: bool,
    box: tuple[F64, F64, F64], body: Body, x: F64, v: F64, u: F64, work: F64,
) -> None:  # fmt: skip
    """Feedback rollout of :func:`riccati.forward_pass` (``closed``) or open loop on v_bar.

    Writes x (N+1, 12) and v (N, 4), ``v_k = clamp(v̄_k + α k_k + K_k (x_k − x̄_k))``;
    ``box`` = (M, lower, upper).
    """
    mix, lower, upper = box
    inv_mass, J, Jinv, g, h = body
    N = v_bar.shape[0]
    for i in range(NX):
        x[0, i] = x_init[i]
    for t in range(N):
        vt = v[t]
        for i in range(NU):
            if closed:
                s = 0.0
                for j in range(NX):
                    s += K[t, i, j] * (x[t, j] - x_bar[t, j])
                vt[i] = min(max(v_bar[t, i] + alpha * k[t, i] + s, lower[i]), upper[i])
            else:
                vt[i] = v_bar[t, i]
        _wrench(mix, vt, u)
        step(x[t], u, inv_mass, J, Jinv, g, h, x[t + 1], work)


@njit(cache=True, error_model="numpy")
def linearise_path(
    x: F64, v: F64, mix: F64, body: Body, Fxv: F64, Fxu: F64, u: F64, work: F64
) -> None:
    """``Fxv[t] = [F_x | F_u M]`` (12, 16) along the trajectory (:func:`ilqr.linearise`)."""
    inv_mass, J, Jinv, g, h = body
    for t in range(v.shape[0]):
        _wrench(mix, v[t], u)
        step_jacobians(x[t], u, inv_mass, J, Jinv, g, h, Fxu, work)
        for i in range(NX):
            for j in range(NX):
                Fxv[t, i, j] = Fxu[i, j]
            for j in range(NU):
                Fxv[t, i, NX + j] = (
                    Fxu[i, 12] * mix[0, j] + Fxu[i, 13] * mix[1, j]
                    + Fxu[i, 14] * mix[2, j] + Fxu[i, 15] * mix[3, j]
                )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _copy(src: F64, dst: F64) -> None:
    """``dst[:, :] = src`` for two arrays of one shape, as plain element loops."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True, error_model="numpy")
def _solve_one(
    x_init: F64, C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64, mix: F64,
    lower: F64, upper: F64, body: Body, v_init: F64, params: Params,
    x: F64, v: F64, side: I8, Fxv: F64,
) -> tuple[float, bool, int, bool]:  # fmt: skip
    """:func:`ilqr.torch_backend.solve` for one problem; writes x (N+1, 12), v (N, 4), side.

    ``params`` = (scalars, alphas, qp_steps) of :func:`numba_settings.pack_settings`; the
    alphas are (1, fallback step lengths...). ``Fxv`` (N, 12, 16) is the linearisation's
    scratch; it ends as ``[F_x | F_v]`` along the returned (x, v) where the solve stopped
    at its convergence test (the last flag).

    Returns:
        ``(cost, converged, iterations, Fxv is the returned solution's)``.
    """
    settings, alphas, qp_steps = params
    N = nu_ref.shape[0]
    max_it, tol = int(settings[ks.MAX_ITERATIONS]), settings[ks.TOL_STEP]
    reg, reg_min, reg_max = settings[ks.REG_INIT], settings[ks.REG_MIN], settings[ks.REG_MAX]
    factor, armijo = settings[ks.REG_FACTOR], settings[ks.ARMIJO]
    noise_rel = settings[ks.ARMIJO_NOISE]
    K = np.zeros((N, NU, NX))
    k = np.zeros((N, NU))
    kw = np.zeros((N, NU))
    xa = np.empty((N + 1, NX))
    va = np.empty((N, NU))
    buf = np.empty((WORK_ROWS, NV))
    jw = np.empty((JAC_ROWS, NV))
    sw = np.empty((5, NX))
    u = np.empty(NU)
    free = np.ones(NU, dtype=np.bool_)
    dd = np.empty(NV)
    Fxu = np.empty((NX, NV))
    box = (mix, lower, upper)
    side[:, :] = 0
    for t in range(N):
        for i in range(NU):
            va[t, i] = min(max(v_init[t, i], lower[i]), upper[i])
    _rollout(x_init, x, va, K, k, 1.0, False, box, body, x, v, u, sw)
    cost = _cost(C, c, nu_ref, C_N, c_N, x_ref_N, x, v, dd)
    Ja = cost
    active, converged, use_warm, it, fresh = True, False, False, 0, False
    while it < max_it:
        linearise_path(x, v, mix, body, Fxv, Fxu, u, jw)
        ok, dV1, dV2 = backward(
            C, c, nu_ref, C_N, c_N, x_ref_N, lower, upper, Fxv, x, v, reg, kw, use_warm,
            K, k, side, settings, qp_steps, buf, free,
        )  # fmt: skip
        kmax = 0.0
        for t in range(N):
            for i in range(NU):
                kmax = nanmax(kmax, abs(k[t, i]))
        if active and ok and kmax <= tol:
            converged = True
        if converged or not active:
            fresh = True  # Fxv is the linearisation at the (x, v) returned
            break
        it += 1
        accepted = False
        if ok:
            for a in alphas:
                _rollout(x_init, x, v, K, k, a, True, box, body, xa, va, u, sw)
                Ja = _cost(C, c, nu_ref, C_N, c_N, x_ref_N, xa, va, dd)
                expected = -(a * dV1 + a * a * dV2)
                noise = noise_rel * (1.0 + abs(cost))
                if (cost - Ja >= armijo * expected) or (expected <= noise and Ja <= cost + noise):
                    accepted = True
                    break
        if accepted:  # element loops, not slice copies: numba would compile their shape check
            _copy(xa, x)
            _copy(va, v)
            cost = Ja
            reg = max(reg / factor, reg_min)
        else:
            reg = reg * factor
        active = reg <= reg_max
        _copy(k, kw)
        use_warm = ok
    return cost, converged, it, fresh


@njit(cache=True, error_model="numpy")
def _solve_problem(b: int, data: Data, bodies: Bodies, params: Params, out: Out) -> None:
    """Solve problem ``b`` of the batch into its rows of the outputs (all batch-major)."""
    x_init, C, c, nu_ref, C_N, c_N, x_ref_N, mix, lower, upper, v_init = data
    inv_mass, J, Jinv, g, h = bodies
    x_out, v_out, side_out, cost_out, conv_out, it_out, fxv_out, fresh_out = out
    bs = 1 if C.shape[0] > 1 else 0
    N = nu_ref.shape[1]
    Fxv = fxv_out[b] if fxv_out.shape[0] > 0 else np.empty((N, NX, NV))
    cost, conv, it, fresh = _solve_one(
        x_init[b], C[b * bs], c[b], nu_ref[b], C_N[b], c_N[b], x_ref_N[b], mix, lower[b],
        upper[b], (inv_mass[b], J[b], Jinv[b], g, h), v_init[b], params,
        x_out[b], v_out[b], side_out[b], Fxv,
    )  # fmt: skip
    cost_out[b], conv_out[b], it_out[b] = cost, conv, it
    if fresh_out.shape[0] > 0:
        fresh_out[b] = fresh


@njit(cache=True, error_model="numpy")
def _solve_serial(data: Data, bodies: Bodies, params: Params, out: Out) -> None:
    """Solve every problem of the batch, one after the other (small batches)."""
    for b in range(data[0].shape[0]):
        _solve_problem(b, data, bodies, params, out)


@njit(cache=True, error_model="numpy", parallel=True)
def _solve_parallel(data: Data, bodies: Bodies, params: Params, out: Out) -> None:
    """:func:`_solve_serial` with the problems spread over numba's threads.

    Each thread solves whole problems with scratch of its own (:func:`_solve_one`
    allocates it), so a problem's arithmetic is the same on any thread, in any batch.
    """
    for b in prange(data[0].shape[0]):
        _solve_problem(b, data, bodies, params, out)


def _time_major(a: npt.NDArray[np.generic]) -> Tensor:
    """(B, T, n) kernel output as the (T, B, n) contiguous tensor the torch solver returns."""
    return torch.from_numpy(a).transpose(0, 1).contiguous()


def run_kernel(packed: Packed, keep_jacobians: bool = False) -> tuple[SolveResult, KernelSolution]:
    """Solve a packed batch (the serial kernel below ``PARALLEL_MIN_BATCH``, else threaded).

    Returns the :class:`SolveResult` and the kernel's own arrays; their ``Fxv`` and
    ``fresh`` are filled when ``keep_jacobians`` (for the adjoint), else empty.
    """
    Bn, N = packed.data[10].shape[0], packed.data[10].shape[1]
    nk = Bn if keep_jacobians else 0
    x = np.empty((Bn, N + 1, NX))
    v = np.empty((Bn, N, NU))
    side = np.empty((Bn, N, NU), dtype=np.int8)
    fxv = np.empty((nk, N, NX, NV))
    fresh = np.zeros(nk, dtype=np.bool_)
    cost = np.empty(Bn)
    conv = np.empty(Bn, dtype=np.bool_)
    its = np.empty(Bn, dtype=np.int64)
    kernel = _solve_parallel if Bn >= PARALLEL_MIN_BATCH else _solve_serial
    kernel(packed.data, packed.bodies, packed.params, (x, v, side, cost, conv, its, fxv, fresh))
    res = SolveResult(
        _time_major(x), _time_major(v), torch.from_numpy(cost), torch.from_numpy(conv),
        int(its.max()) if Bn else 0, _time_major(side), [],
    )  # fmt: skip
    return res, KernelSolution(x, v, side, fxv, fresh)


def run_packed(packed: Packed) -> SolveResult:
    """Solve a packed batch: the serial kernel below ``PARALLEL_MIN_BATCH``, else threaded."""
    return run_kernel(packed)[0]


def solve(problem: Problem, v_init: Tensor, config: ILQRConfig) -> SolveResult:
    """:func:`.torch_backend.solve` in numba: same arguments, same :class:`SolveResult`.

    Args:
        problem: float64 CPU problem (read, never differentiated), from
            :func:`build_problem` or :func:`compact_problem`.
        v_init: (N, B, 4) initial controls (projected onto the box).
        config: solver settings.

    Returns:
        :class:`SolveResult` with x (N+1, B, 12), v (N, B, 4), cost (B,), converged (B,),
        iterations (largest over the batch), side (N, B, 4) and an empty history.
    """
    return run_packed(pack(problem, v_init, config))


def numba_solve(
    data: OCPData, static: OCPStatic, v_init: Tensor, config: ILQRConfig
) -> SolveResult:
    """The numba solve of one batch of problems (same signature as ``torch_solve``)."""
    return solve(compact_problem(data, static), v_init, config)


__all__ = [
    "PARALLEL_MIN_BATCH",
    "KernelSolution",
    "Packed",
    "compact_problem",
    "linearise_path",
    "numba_solve",
    "pack",
    "problem_arrays",
    "run_kernel",
    "run_packed",
    "solve",
]
