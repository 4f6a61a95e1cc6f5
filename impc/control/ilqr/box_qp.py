r"""Batched box-constrained QP by projected Newton (Bertsekas 1982; Tassa et al. 2014).

Solves, for every problem in the batch,

.. math::
    \min_{\delta}\ \tfrac12 \delta^\top H \delta + g^\top \delta
    \quad \text{s.t.}\quad l \le \delta \le h,

with :math:`H` symmetric positive definite (n small: the 4 controls of one stage). Each
iteration fixes the *clamped* set
:math:`\mathcal{C} = \{i : (\delta_i = l_i \wedge \nabla_i > 0) \vee (\delta_i = h_i \wedge
\nabla_i < 0)\}`, takes the Newton step on the free set
:math:`\Delta_f = -H_{ff}^{-1} \nabla_f` (:math:`\Delta_{\mathcal C} = 0`) and a projected
Armijo line search over step lengths evaluated in parallel. On a quadratic the iteration is
finite: once the clamped set is right one full step is exact. The factor of :math:`H_{ff}`
at the solution is what the control-limited DDP backward pass needs for its feedback gain.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.control.settings import DEFAULT_SETTINGS, ILQRConfig


class BoxQPResult(NamedTuple):
    """Solution of a batch of box QPs.

    Attributes:
        delta: (B, n) minimiser.
        side: (B, n) int8: -1 clamped at the lower bound, +1 at the upper bound, 0 free.
        iterations: projected-Newton iterations taken (largest over the batch).
    """

    delta: Tensor
    side: Tensor
    iterations: int


def masked_matrix(H: Tensor, free: Tensor) -> Tensor:
    """``D H D + (I − D)`` with ``D = diag(free)``: H restricted to the free set, identity else.

    Args:
        H: (..., n, n) matrix.
        free: (..., n) bool mask.

    Returns:
        (..., n, n) matrix whose inverse applied to a free-masked vector solves the free block.
    """
    # H: (..., n, n), free: (..., n)
    f = free.to(H.dtype)
    eye = torch.eye(H.shape[-1], dtype=H.dtype, device=H.device)
    return H * (f.unsqueeze(-1) * f.unsqueeze(-2)) + eye * (1.0 - f).unsqueeze(-1)


def _value(H: Tensor, g: Tensor, d: Tensor) -> Tensor:
    # H: (B, n, n), g: (B, n), d: (..., B, n) -> (..., B)
    Hd = (H @ d.unsqueeze(-1)).squeeze(-1)
    return (d * (0.5 * Hd + g)).sum(-1)


def solve_box_qp(
    H: Tensor,
    g: Tensor,
    lower: Tensor,
    upper: Tensor,
    warm: Tensor | None = None,
    settings: ILQRConfig = DEFAULT_SETTINGS,
) -> BoxQPResult:
    """Minimise ``½ δᵀHδ + gᵀδ`` over ``lower ≤ δ ≤ upper``, batched.

    Args:
        H: (B, n, n) symmetric positive definite.
        g: (B, n) linear term.
        lower: (B, n) lower bounds (may be -inf).
        upper: (B, n) upper bounds (may be +inf), ``lower ≤ upper``.
        warm: (B, n) optional starting point (projected onto the box).
        settings: ``qp_max_iterations`` (projected-Newton cap), ``qp_tol`` (stop when the
            free-set gradient is below ``qp_tol·(1 + |g|)``, ∞-norm), ``qp_armijo`` and
            ``qp_steps`` (the projected line search).

    Returns:
        :class:`BoxQPResult` with the minimiser and the clamped sides.
    """
    # H: (B, n, n), g: (B, n), lower/upper: (B, n)
    steps = torch.tensor(settings.qp_steps, dtype=H.dtype, device=H.device).view(-1, 1, 1)
    # Unconstrained Newton point first: most stages of most problems never touch a bound.
    L, _ = torch.linalg.cholesky_ex(H)
    d_free = -torch.cholesky_solve(g.unsqueeze(-1), L).squeeze(-1)
    inside = (d_free >= lower) & (d_free <= upper)
    if bool(inside.all()):
        return BoxQPResult(d_free, torch.zeros_like(g, dtype=torch.int8), 0)
    d = torch.where(inside.all(-1, keepdim=True), d_free, (warm if warm is not None else d_free))
    d = torch.minimum(torch.maximum(d, lower), upper)
    scale = settings.qp_tol * (1.0 + g.abs().amax(-1))
    done = inside.all(-1)
    side = torch.zeros_like(g, dtype=torch.int8)
    it = 0
    for it in range(1, settings.qp_max_iterations + 1):  # noqa: B007
        grad = (H @ d.unsqueeze(-1)).squeeze(-1) + g
        at_lo = (d <= lower) & (grad > 0)
        at_hi = (d >= upper) & (grad < 0)
        free = ~(at_lo | at_hi)
        side = at_hi.to(torch.int8) - at_lo.to(torch.int8)
        gfree = torch.where(free, grad, torch.zeros_like(grad))
        done = done | (gfree.abs().amax(-1) <= scale)
        if bool(done.all()):
            break
        Lf, _ = torch.linalg.cholesky_ex(masked_matrix(H, free))
        step = -torch.cholesky_solve(gfree.unsqueeze(-1), Lf).squeeze(-1)
        cand = torch.minimum(torch.maximum(d + steps * step, lower), upper)  # (S, B, n)
        f0 = _value(H, g, d)
        fc = _value(H, g, cand)
        ok = fc <= f0 + settings.qp_armijo * ((cand - d) * grad).sum(-1)  # (S, B)
        ok[-1] = True
        first = torch.argmax(ok.to(torch.int8), 0)  # first acceptable step length
        best = cand.gather(0, first.view(1, -1, 1).expand(1, *d.shape)).squeeze(0)
        d = torch.where(done.unsqueeze(-1), d, best)
    return BoxQPResult(d, side, it)


__all__ = ["BoxQPResult", "masked_matrix", "solve_box_qp"]
