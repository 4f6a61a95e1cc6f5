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

Only the solve phase lives here; after it ``ImplicitMPC`` differentiates by the numba
adjoint of :mod:`.numba_adjoint` (the torch one of :mod:`impc.control.gradients` is its
reference).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import torch
from numba import njit, prange
from torch import Tensor

from impc.arrays import F64, I8
from impc.control.ilqr import numba_settings as ks
from impc.control.ilqr.numba_model import JAC_ROWS, step, step_jacobians
from impc.control.ilqr.numba_riccati import WORK_ROWS, backward, nanmax
from impc.control.ilqr.result import SolveResult
from impc.control.problem import OCPData, OCPStatic, Problem, build_problem
from impc.control.settings import ILQRConfig

NX, NU, NV = 12, 4, 16
Body = tuple[float, F64, F64, float, float]  # (1/m, J, J⁻¹, g, dt)
# Kernel arguments of a batch (all batch-major): the problem data, the bodies, the packed
# settings (numba_settings.pack_settings) and the outputs.
Data = tuple[F64, F64, F64, F64, F64, F64, F64, F64, F64, F64, F64]
# (x_init, C, c, nu_ref, C_N, c_N, x_ref_N, mix, lower, upper, v_init)
Bodies = tuple[F64, F64, F64, float, float]  # (1/m (B,), J, J⁻¹, g, dt)
Params = tuple[F64, F64, F64]  # (scalars, alphas, qp_steps)
Out = tuple[F64, F64, I8, F64, npt.NDArray[np.bool_], npt.NDArray[np.int64]]
# (x, v, side, cost, converged, iterations)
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
def _solve_one(
    x_init: F64, C: F64, c: F64, nu_ref: F64, C_N: F64, c_N: F64, x_ref_N: F64, mix: F64,
    lower: F64, upper: F64, body: Body, v_init: F64, params: Params,
    x: F64, v: F64, side: I8,
) -> tuple[float, bool, int]:  # fmt: skip
    """:func:`ilqr.torch_backend.solve` for one problem; writes x (N+1, 12), v (N, 4), side.

    ``params`` = (scalars, alphas, qp_steps) of :func:`numba_settings.pack_settings`; the
    alphas are (1, fallback step lengths...).

    Returns:
        ``(cost, converged, iterations)``.
    """
    settings, alphas, qp_steps = params
    N = nu_ref.shape[0]
    max_it, tol = int(settings[ks.MAX_ITERATIONS]), settings[ks.TOL_STEP]
    reg, reg_min, reg_max = settings[ks.REG_INIT], settings[ks.REG_MIN], settings[ks.REG_MAX]
    factor, armijo = settings[ks.REG_FACTOR], settings[ks.ARMIJO]
    noise_rel = settings[ks.ARMIJO_NOISE]
    Fxv = np.empty((N, NX, NV))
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
    active, converged, use_warm, it = True, False, False, 0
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
        if accepted:
            x[:, :] = xa
            v[:, :] = va
            cost = Ja
            reg = max(reg / factor, reg_min)
        else:
            reg = reg * factor
        active = reg <= reg_max
        kw[:, :] = k
        use_warm = ok
    return cost, converged, it


@njit(cache=True, error_model="numpy")
def _solve_problem(b: int, data: Data, bodies: Bodies, params: Params, out: Out) -> None:
    """Solve problem ``b`` of the batch into its rows of the outputs (all batch-major)."""
    x_init, C, c, nu_ref, C_N, c_N, x_ref_N, mix, lower, upper, v_init = data
    inv_mass, J, Jinv, g, h = bodies
    x_out, v_out, side_out, cost_out, conv_out, it_out = out
    bs = 1 if C.shape[0] > 1 else 0
    cost, conv, it = _solve_one(
        x_init[b], C[b * bs], c[b], nu_ref[b], C_N[b], c_N[b], x_ref_N[b], mix, lower[b],
        upper[b], (inv_mass[b], J[b], Jinv[b], g, h), v_init[b], params,
        x_out[b], v_out[b], side_out[b],
    )  # fmt: skip
    cost_out[b], conv_out[b], it_out[b] = cost, conv, it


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


def _np(t: Tensor) -> F64:
    out: F64 = t.detach().contiguous().numpy()
    return out


def _time_major(a: npt.NDArray[np.generic]) -> Tensor:
    """(B, T, n) kernel output as the (T, B, n) contiguous tensor the torch solver returns."""
    return torch.from_numpy(a).transpose(0, 1).contiguous()


def compact_problem(data: OCPData, static: OCPStatic) -> Problem:
    """:func:`build_problem` keeping a broadcast stage weight broadcast.

    ``MPC.forward`` expands one (16, 16) weight to (B, N, 16, 16); building C from the
    expanded view would form B·N identical products and copy them into the kernel. Here a
    batch or time axis of ``data.Q`` with stride 0 is cut to length 1, so the problem's ``C``
    is (1|N, 1|B, 16, 16): valid input for :func:`solve` only.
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


def pack(problem: Problem, v_init: Tensor, config: ILQRConfig) -> Packed:
    """The kernel's arguments for ``problem`` from ``v_init`` (N, B, 4) (views where it can).

    Raises:
        ValueError: the problem is not float64 on the CPU.
    """
    # v_init: (N, B, 4); problem tensors time-major, passed batch-major to the kernel
    if v_init.dtype != torch.float64 or v_init.device.type != "cpu":
        raise ValueError("the numba solver needs float64 tensors on the CPU")
    body = problem.body
    data = (
        _np(problem.x_init), _np(problem.C.transpose(0, 1)), _np(problem.c.transpose(0, 1)),
        _np(problem.nu_ref.transpose(0, 1)), _np(problem.C_N), _np(problem.c_N),
        _np(problem.x_ref_N), _np(problem.mix), _np(problem.lower), _np(problem.upper),
        _np(v_init.transpose(0, 1)),
    )  # fmt: skip
    bodies = (
        _np(body.inv_mass), _np(body.inertia), _np(body.inertia_inv), float(body.gravity_m_s2),
        float(body.dt_s),
    )  # fmt: skip
    packed = ks.pack_settings(config)
    return Packed(data, bodies, (packed.scalars, packed.alphas, packed.qp_steps))


def run_packed(packed: Packed) -> SolveResult:
    """Solve a packed batch: the serial kernel below ``PARALLEL_MIN_BATCH``, else threaded."""
    Bn, N = packed.data[10].shape[0], packed.data[10].shape[1]
    x = np.empty((Bn, N + 1, NX))
    v = np.empty((Bn, N, NU))
    side = np.empty((Bn, N, NU), dtype=np.int8)
    cost = np.empty(Bn)
    conv = np.empty(Bn, dtype=np.bool_)
    its = np.empty(Bn, dtype=np.int64)
    kernel = _solve_parallel if Bn >= PARALLEL_MIN_BATCH else _solve_serial
    kernel(packed.data, packed.bodies, packed.params, (x, v, side, cost, conv, its))
    return SolveResult(
        _time_major(x), _time_major(v), torch.from_numpy(cost), torch.from_numpy(conv),
        int(its.max()) if Bn else 0, _time_major(side), [],
    )  # fmt: skip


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
    "Packed",
    "compact_problem",
    "linearise_path",
    "numba_solve",
    "pack",
    "run_packed",
    "solve",
]
