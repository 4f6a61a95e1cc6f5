r"""Batched box-constrained iLQR (Gauss–Newton DDP) with line search and LM regularisation.

Each iteration linearises the RK4 model along the nominal trajectory (vectorised over the
horizon), runs the control-limited backward pass (:mod:`impc.control.ilqr.riccati`) and a feedback
forward pass. Step lengths: α = 1 for every problem first; only if some problem fails the
Armijo test :math:`\bar J - J(\alpha) \ge c_1 (-\alpha\,dV_1 - \alpha^2 dV_2)` is a second,
batched rollout over the remaining α tried. A problem whose step is rejected for every α
keeps its trajectory and multiplies its regularisation λ by ``reg_factor`` (accepted steps
divide it), so the cost never increases. A problem is converged when its Newton step
satisfies :math:`\max_k \|k_k\|_\infty \le` ``tol_step``; from then on it is not updated.
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.control.ilqr.result import IterationRecord, SolveResult
from impc.control.ilqr.riccati import Gains, backward_pass, forward_pass
from impc.control.model import step_jacobians
from impc.control.problem import (
    OCPData,
    OCPStatic,
    Problem,
    build_problem,
    rollout,
    stage_gradients,
    to_wrench,
    total_cost,
)
from impc.control.settings import DEFAULT_SETTINGS, ILQRConfig


def linearise(problem: Problem, x: Tensor, v: Tensor) -> tuple[Tensor, Tensor]:
    """RK4 Jacobians along a trajectory: ``F_x`` (N, B, 12, 12), ``F_v = F_u M`` (N, B, 12, 4)."""
    # x: (N+1, B, 12), v: (N, B, 4)
    _, Fx, Fu = step_jacobians(x[:-1], to_wrench(v, problem.mix), problem.body)
    return Fx, Fu @ problem.mix


def gauss_newton_backward(
    problem: Problem,
    x: Tensor,
    v: Tensor,
    reg: Tensor | None,
    side: Tensor | None = None,
    target: Tensor | None = None,
    warm_k: Tensor | None = None,
    settings: ILQRConfig = DEFAULT_SETTINGS,
) -> Gains:
    """Backward pass of the Gauss–Newton model at (x, v): box QPs unless ``side`` is given."""
    # x: (N+1, B, 12), v: (N, B, 4)
    Fx, Fv = linearise(problem, x, v)
    g, gN = stage_gradients(problem, x, v)
    bounds = None if side is not None else (problem.lower - v, problem.upper - v)
    return backward_pass(
        problem.C, g, problem.C_N, gN, Fx, Fv, reg, bounds, side, target, warm_k, settings
    )


def _side_target(problem: Problem, v: Tensor, side: Tensor) -> Tensor:
    # step that puts clamped controls on their bound: (N, B, 4)
    lo, hi = problem.lower - v, problem.upper - v
    return torch.where(side < 0, lo, torch.where(side > 0, hi, torch.zeros_like(v)))


def gn_step(
    problem: Problem,
    x: Tensor,
    v: Tensor,
    side: Tensor,
    alpha: Tensor | None = None,
    reg: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """One differentiable iLQR iteration with a fixed clamped set (no QP iterations).

    Args:
        problem: problem (its tensors may require grad).
        x: (N+1, B, 12) nominal states.
        v: (N, B, 4) nominal controls.
        side: (N, B, 4) clamped set to hold.
        alpha: (B,) step lengths (None: 1).
        reg: (B,) λ (None: 0).

    Returns:
        New ``(x (N+1, B, 12), v (N, B, 4))``.
    """
    # x: (N+1, B, 12), v: (N, B, 4), side: (N, B, 4)
    gains = gauss_newton_backward(problem, x, v, reg, side, _side_target(problem, v, side))
    a = x.new_ones(1, 1) if alpha is None else alpha.unsqueeze(0)
    xs, vs = forward_pass(
        problem.body, problem.x_init, x, v, gains, a, problem.mix, problem.lower, problem.upper
    )
    return xs[0], vs[0]


def solve(
    problem: Problem, v_init: Tensor, config: ILQRConfig, record: bool = False
) -> SolveResult:
    """Run box-constrained iLQR from ``v_init`` (N, B, 4) (projected onto the box).

    Call under ``torch.no_grad()``; gradients come from :mod:`impc.control.gradients`.
    """
    # v_init: (N, B, 4)
    v = torch.minimum(torch.maximum(v_init, problem.lower), problem.upper)
    x = rollout(problem, v)
    J = total_cost(problem, x, v)
    Bn = v.shape[1]
    reg = torch.full((Bn,), config.reg_init, dtype=v.dtype, device=v.device)
    active = torch.ones(Bn, dtype=torch.bool, device=v.device)
    converged = torch.zeros_like(active)
    history: list[IterationRecord] = []
    side = torch.zeros_like(v, dtype=torch.int8)
    warm_k: Tensor | None = None
    it = 0
    while it < config.max_iterations:
        gains = gauss_newton_backward(problem, x, v, reg, warm_k=warm_k, settings=config)
        side = gains.side
        small = gains.k.abs().amax((0, 2)) <= config.tol_step
        converged = converged | (active & small & gains.ok)
        active = active & ~converged
        if not bool(active.any()):
            break
        it += 1
        alpha = torch.ones(1, Bn, dtype=v.dtype, device=v.device)
        xa, va, Ja, ok = _line_search(problem, x, v, J, gains, alpha, config)
        chosen = torch.ones_like(J)
        if bool((active & ~ok[0]).any()):
            alpha2 = torch.tensor(config.alphas_fallback, dtype=v.dtype, device=v.device)
            alpha2 = alpha2.view(-1, 1)
            xb, vb, Jb, okb = _line_search(problem, x, v, J, gains, alpha2, config)
            xa, va, Ja = torch.cat((xa, xb)), torch.cat((va, vb)), torch.cat((Ja, Jb))
            ok = torch.cat((ok, okb))
            alpha = torch.cat((alpha.expand(1, Bn), alpha2.expand(-1, Bn)))
        first = torch.argmax(ok.to(torch.int8), 0)  # (B,) first acceptable α
        accepted = active & ok.any(0)
        idx = torch.arange(Bn, device=v.device)
        chosen = alpha.expand(-1, Bn)[first, idx]
        m = accepted.view(1, -1, 1)
        x = torch.where(m, xa[first, :, idx].transpose(0, 1), x)
        v = torch.where(m, va[first, :, idx].transpose(0, 1), v)
        J = torch.where(accepted, Ja[first, idx], J)
        if record:
            history.append(IterationRecord(side, chosen, reg.clone(), accepted))
        reg = torch.where(
            accepted,
            torch.clamp(reg / config.reg_factor, min=config.reg_min),
            reg * config.reg_factor,
        )
        active = active & (reg <= config.reg_max)
        warm_k = gains.k
    return SolveResult(x, v, J, converged, it, side, history)


def _line_search(
    problem: Problem, x: Tensor, v: Tensor, J: Tensor, gains: Gains, alpha: Tensor,
    config: ILQRConfig,
) -> tuple[Tensor, Tensor, Tensor, Tensor]:  # fmt: skip
    # alpha: (A, B|1) -> rollouts x (A, N+1, B, 12), v (A, N, B, 4), cost and acceptance (A, B)
    xa, va = forward_pass(
        problem.body, problem.x_init, x, v, gains, alpha, problem.mix, problem.lower,
        problem.upper,
    )  # fmt: skip
    Ja = total_cost(problem, xa, va)
    return xa, va, Ja, _accept(J, Ja, alpha, gains, config) & gains.ok


def _accept(J: Tensor, Ja: Tensor, alpha: Tensor, gains: Gains, config: ILQRConfig) -> Tensor:
    # J: (B,), Ja: (A, B), alpha: (A, B|1) -> (A, B) Armijo test, robust to round-off
    expected = -(alpha * gains.dV1 + alpha * alpha * gains.dV2)
    noise = config.armijo_noise * (1.0 + J.abs())
    return (J - Ja >= config.armijo * expected) | ((expected <= noise) & (Ja <= J + noise))


def torch_solve(
    data: OCPData, static: OCPStatic, v_init: Tensor, config: ILQRConfig
) -> SolveResult:
    """The torch iLQR solve of one batch of problems (the reference backend)."""
    return solve(build_problem(data, static), v_init, config)


__all__ = [
    "gauss_newton_backward",
    "gn_step",
    "linearise",
    "solve",
    "torch_solve",
]
