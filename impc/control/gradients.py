r"""Gradients of the MPC solution: one-step, k-step, unrolled and implicit (KKT adjoint).

At a converged solution :math:`z^* = (x^*, v^*, \lambda^*)` the residual
:math:`R(z, \theta) = 0` of the KKT conditions (stage stationarity
:math:`\nabla_\nu \ell_k + F_k^\top \lambda_{k+1} - [\lambda_k; 0] = 0` on the free controls,
dynamics :math:`F(x_k, v_k; \theta) - x_{k+1} = 0`, :math:`x_{init} - x_0 = 0`, clamped
controls fixed) gives, by the implicit-function theorem (Amos et al. 2018, §4),

.. math::
    \frac{\mathrm d \ell_{out}}{\mathrm d\theta} = w^\top \frac{\partial R}{\partial\theta},
    \qquad \frac{\partial R}{\partial z} w = -\frac{\partial \ell_{out}}{\partial z}.

:math:`\partial R/\partial z` is the KKT matrix of an LQR with stage Hessians
:math:`H_k = C_k + \nabla^2_{\nu\nu}(\lambda_{k+1}^\top F(\nu_k))` (the second term, the
dynamics curvature, is what Gauss–Newton drops; ``exact_hessian`` keeps it), the same
:math:`F_x, F_v`, the clamped controls fixed and the incoming gradient as linear term: one
extra Riccati pass gives :math:`w = (\delta\nu, \delta\lambda)`. Then
:math:`w^\top \partial R/\partial\theta` is one autograd call on the scalar
:math:`S(\theta) = \sum_k \delta\nu_k^\top\nabla\ell_k + \lambda_{k+1}^\top(F_x\delta x_k +
F_v\delta v_k) + \delta\lambda_{k+1}^\top F(\nu_k) + \delta\lambda_0^\top x_{init}` with
:math:`z^*, w` held constant. Saved tensors: the solution and the problem data, O(N·B),
independent of the iteration count.

Away from a minimum (an iteration cap, a solve that stopped early) the exact Hessian can be
indefinite on the free controls, and the adjoint LQR has no solution. Such a problem's
adjoint drops the curvature (its Gauss–Newton gradient, what ``exact_hessian=False`` gives),
in both backends; a problem whose Gauss–Newton LQR fails too gets NaN gradients, never
numbers from a failed factorisation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from impc.control.ilqr.numba_adjoint import Solved, implicit_vjp_numba
from impc.control.ilqr.numba_backend import compact_problem, numba_solve, pack, run_kernel
from impc.control.ilqr.result import SolveResult
from impc.control.ilqr.riccati import backward_pass
from impc.control.ilqr.torch_backend import linearise
from impc.control.model import step, step_jacobians
from impc.control.problem import OCPData, OCPStatic, build_problem, stage_gradients, to_wrench
from impc.control.settings import GradMode, ILQRConfig


def _mv(M: Tensor, v: Tensor) -> Tensor:
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def dynamics_curvature(
    problem_x: Tensor, v: Tensor, lam_next: Tensor, static: OCPStatic, data: OCPData
) -> Tensor:
    """``∇²_ν (λ_{k+1}ᵀ F(x_k, M v_k))`` for every stage: (N, B, 16, 16).

    Args:
        problem_x: (N, B, 12) states x_0..x_{N-1}.
        v: (N, B, 4) controls.
        lam_next: (N, B, 12) costates λ_1..λ_N.
        static: static problem data.
        data: problem data (detached).
    """
    # problem_x: (N, B, 12), v: (N, B, 4), lam_next: (N, B, 12)
    problem = build_problem(data, static)
    with torch.enable_grad():
        nu = torch.cat((problem_x, v), -1).detach().requires_grad_(True)
        xn = step(nu[..., :12], to_wrench(nu[..., 12:], static.mix), problem.body)
        (grad,) = torch.autograd.grad((lam_next * xn).sum(), nu, create_graph=True)
        rows = [
            torch.autograd.grad(grad[..., i].sum(), nu, retain_graph=True)[0]
            for i in range(nu.shape[-1])
        ]
    return torch.stack(rows, -2)


def implicit_vjp(
    data: OCPData,
    static: OCPStatic,
    x: Tensor,
    v: Tensor,
    side: Tensor,
    grad_x: Tensor,
    grad_v: Tensor,
    exact_hessian: bool,
    needs: tuple[bool, ...],
) -> tuple[Tensor | None, ...]:
    """Vector–Jacobian product of the solution map at a KKT point (module docstring).

    Args:
        data: problem data (detached).
        static: static data.
        x: (N+1, B, 12) solution states.
        v: (N, B, 4) solution controls.
        side: (N, B, 4) clamped set at the solution.
        grad_x: (N+1, B, 12) ∂ℓ_out/∂x.
        grad_v: (N, B, 4) ∂ℓ_out/∂v.
        exact_hessian: include the dynamics curvature in the adjoint LQR.
        needs: which fields of ``data`` need a gradient.

    Returns:
        One gradient (or None) per field of :class:`OCPData`.
    """
    # x: (N+1, B, 12), v: (N, B, 4), grad_x: (N+1, B, 12), grad_v: (N, B, 4)
    with torch.no_grad():
        problem = build_problem(data, static)
        Fx, Fv = linearise(problem, x, v)
        g, gN = stage_gradients(problem, x, v)
        N = v.shape[0]
        lam = [gN]
        for t in range(N - 1, 0, -1):
            lam.append(g[t, :, :12] + _mv(Fx[t].mT, lam[-1]))
        lam_next = torch.stack(lam[::-1])  # λ_1..λ_N: (N, B, 12)
        H = problem.C
        if exact_hessian:
            H = H + dynamics_curvature(x[:-1], v, lam_next, static, data)
        gin = torch.cat((grad_x[:-1], grad_v), -1)
        gains = backward_pass(H, gin, problem.C_N, grad_x[-1], Fx, Fv, None, None, side, None)
        if exact_hessian and not bool(gains.ok.all()):  # Gauss–Newton where H is indefinite
            H = torch.where(gains.ok.view(1, -1, 1, 1), H, problem.C.expand_as(H))
            gains = backward_pass(H, gin, problem.C_N, grad_x[-1], Fx, Fv, None, None, side, None)
        dx = [torch.zeros_like(x[0])]
        dv = []
        for t in range(N):
            dvt = gains.k[t] + _mv(gains.K[t], dx[-1])
            dv.append(dvt)
            dx.append(_mv(Fx[t], dx[-1]) + _mv(Fv[t], dvt))
        dxs, dvs = torch.stack(dx), torch.stack(dv)
        dnu = torch.cat((dxs[:-1], dvs), -1)
        dlam = [_mv(problem.C_N, dxs[-1]) + grad_x[-1]]
        for t in range(N - 1, -1, -1):
            hx = _mv(H[t, :, :12, :], dnu[t]) + gin[t, :, :12]
            dlam.append(hx + _mv(Fx[t].mT, dlam[-1]))
        dlam_all = torch.stack(dlam[::-1])  # δλ_0..δλ_N: (N+1, B, 12)
    with torch.enable_grad():
        leaves = [t.detach().requires_grad_(n) for t, n in zip(data, needs, strict=True)]
        prob = build_problem(OCPData(*leaves), static)
        gθ, gNθ = stage_gradients(prob, x, v)
        _, Fxθ, Fuθ = _step_jac(prob, x, v)
        xn = step(x[:-1], to_wrench(v, static.mix), prob.body)
        S = (dnu * gθ).sum() + (dxs[-1] * gNθ).sum()
        S = S + (lam_next * (_mv(Fxθ, dxs[:-1]) + _mv(Fuθ, to_wrench(dvs, static.mix)))).sum()
        S = S + (dlam_all[1:] * xn).sum() + (dlam_all[0] * prob.x_init).sum()
        wanted = [leaf for leaf, n in zip(leaves, needs, strict=True) if n]
        grads = torch.autograd.grad(S, wanted, allow_unused=True) if wanted else ()
    out: list[Tensor | None] = []
    it = iter(grads)
    failed = ~gains.ok  # the adjoint LQR had no positive-definite free Q_vv: no gradient
    for n in needs:
        grad = next(it) if n else None
        if grad is not None and bool(failed.any()):
            grad = grad.masked_fill(failed.view(-1, *([1] * (grad.dim() - 1))), math.nan)
        out.append(grad)
    return tuple(out)


def _step_jac(prob: Any, x: Tensor, v: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    result: tuple[Tensor, Tensor, Tensor] = step_jacobians(
        x[:-1], to_wrench(v, prob.mix), prob.body
    )
    return result


class ImplicitMPC(torch.autograd.Function):
    """Solve without a graph (with ``solver``: torch or numba backend); differentiate by
    :func:`implicit_vjp` in the backward, which needs only the converged solution."""

    @staticmethod
    def forward(
        ctx: Any,
        solver: Callable[[OCPData, OCPStatic, Tensor, ILQRConfig], SolveResult],
        static: OCPStatic,
        config: ILQRConfig,
        exact_hessian: bool,
        info: dict[str, Any],
        v_init: Tensor,
        *fields: Tensor,
    ) -> tuple[Tensor, Tensor]:
        data = OCPData(*fields)
        ctx.problem = ctx.solved = None
        if solver is numba_solve:  # keep the solve's problem and arrays for the numba adjoint
            ctx.problem = compact_problem(data, static)
            packed = pack(ctx.problem, v_init, config)
            res, kernel = run_kernel(packed, keep_jacobians=True)
            ctx.solved = Solved(packed, kernel)
        else:
            res = solver(data, static, v_init, config)
        info["result"] = res
        ctx.static, ctx.exact_hessian = static, exact_hessian
        ctx.save_for_backward(res.x, res.v, res.side, *fields)
        return res.x, res.v

    @staticmethod
    def backward(ctx: Any, grad_x: Tensor, grad_v: Tensor) -> tuple[Tensor | None, ...]:
        x, v, side, *fields = ctx.saved_tensors
        needs = tuple(ctx.needs_input_grad[6:])
        data = OCPData(*fields)
        if ctx.problem is not None:
            grads = implicit_vjp_numba(
                data, ctx.static, x, v, side, grad_x, grad_v, ctx.exact_hessian, needs,
                ctx.problem, ctx.solved,
            )  # fmt: skip
        else:
            grads = implicit_vjp(
                data, ctx.static, x, v, side, grad_x, grad_v, ctx.exact_hessian, needs
            )
        return (None, None, None, None, None, None, *grads)


__all__ = ["GradMode", "ImplicitMPC", "dynamics_curvature", "implicit_vjp"]
