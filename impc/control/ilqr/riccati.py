r"""Control-limited DDP backward pass and the feedback forward pass (Tassa et al. 2014).

With the quadratic model of the cost-to-go :math:`V_{k+1}(\delta x) = \tfrac12\delta x^\top
V_{k+1}\delta x + v_{k+1}^\top \delta x`, stage Hessian :math:`H_k` and gradient :math:`g_k` in
:math:`\nu = [x; v]` and the linearised dynamics :math:`F_k = [F_x\ F_v]`,

.. math::
    \mathcal Q_k = H_k + F_k^\top V_{k+1} F_k,\qquad q_k = g_k + F_k^\top v_{k+1}.

The control step solves the box QP
:math:`\min_{\delta v} \tfrac12\delta v^\top(\mathcal Q_{vv}+\lambda I)\delta v + q_v^\top\delta v`
on :math:`v^{lo}-\bar v \le \delta v \le v^{hi}-\bar v` (:mod:`impc.control.ilqr.box_qp`),
giving the feed-forward :math:`k_k` and clamped set; the feedback acts on the free set only,
:math:`K_k = -(\mathcal Q_{vv})_{ff}^{-1}(\mathcal Q_{vx})_f` (zero rows where clamped), and

.. math::
    V_k = \mathcal Q_{xx} + K^\top\mathcal Q_{vv}K + K^\top\mathcal Q_{vx} + \mathcal Q_{xv}K,
    \quad v_k = q_x + K^\top\mathcal Q_{vv}k + K^\top q_v + \mathcal Q_{xv}k .

With a *given* clamped set (``side``/``target``) the same pass is a plain LQR with those
controls fixed: that is what the differentiable passes and the implicit adjoint use.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from impc.control.ilqr.box_qp import masked_matrix, solve_box_qp
from impc.control.model import RigidBody, step
from impc.control.problem import to_wrench
from impc.control.settings import DEFAULT_SETTINGS, ILQRConfig


class Gains(NamedTuple):
    """Result of a backward pass.

    Attributes:
        K: (N, B, 4, 12) feedback gains.
        k: (N, B, 4) feed-forward steps.
        side: (N, B, 4) int8 clamped side (-1 lower, +1 upper, 0 free).
        dV1: (B,) Σ kᵀq_v (expected cost change is α dV1 + α² dV2).
        dV2: (B,) ½ Σ kᵀ Q_vv k.
        ok: (B,) False where a Q_vv was not positive definite.
    """

    K: Tensor
    k: Tensor
    side: Tensor
    dV1: Tensor  # noqa: N815
    dV2: Tensor  # noqa: N815
    ok: Tensor


def _mv(M: Tensor, v: Tensor) -> Tensor:
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def backward_pass(
    H: Tensor,
    g: Tensor,
    H_N: Tensor,
    g_N: Tensor,
    Fx: Tensor,
    Fv: Tensor,
    reg: Tensor | None = None,
    bounds: tuple[Tensor, Tensor] | None = None,
    side: Tensor | None = None,
    target: Tensor | None = None,
    warm_k: Tensor | None = None,
    settings: ILQRConfig = DEFAULT_SETTINGS,
) -> Gains:
    """Riccati recursion with box-constrained (or fixed-active-set) control steps.

    Args:
        H: (N, B, 16, 16) stage Hessians in ν = [x; v].
        g: (N, B, 16) stage gradients.
        H_N: (B, 12, 12) terminal Hessian.
        g_N: (B, 12) terminal gradient.
        Fx: (N, B, 12, 12) ∂x_{k+1}/∂x_k.
        Fv: (N, B, 12, 4) ∂x_{k+1}/∂v_k.
        reg: (B,) Levenberg–Marquardt term λ added to Q_vv for the step (None: 0).
        bounds: ``(δv_lo, δv_hi)`` each (N, B, 4): solve a box QP per stage.
        side: (N, B, 4) int8 fixed clamped set (used when ``bounds`` is None).
        target: (N, B, 4) the step of the clamped controls (with ``side``).
        warm_k: (N, B, 4) warm start for the box QPs (previous feed-forward).
        settings: the box QPs' settings (``qp_*`` fields).

    Returns:
        :class:`Gains`.
    """
    # H: (N, B, 16, 16), g: (N, B, 16), Fx: (N, B, 12, 12), Fv: (N, B, 12, 4)
    N, Bn = g.shape[0], g.shape[1]
    nx = Fx.shape[-1]
    V, v = H_N, g_N
    Ks: list[Tensor] = []
    ks: list[Tensor] = []
    sides: list[Tensor] = []
    dV1 = g.new_zeros(Bn)
    dV2 = g.new_zeros(Bn)
    ok = torch.ones(Bn, dtype=torch.bool, device=g.device)
    F = torch.cat((Fx, Fv), -1)  # (N, B, 12, 16)
    eye_u = torch.eye(Fv.shape[-1], dtype=g.dtype, device=g.device)
    for t in range(N - 1, -1, -1):
        Ft = F[t]
        FtT_V = Ft.mT @ V
        Qm = H[t] + FtT_V @ Ft
        q = g[t] + _mv(Ft.mT, v)
        Qxx, Qxu = Qm[..., :nx, :nx], Qm[..., :nx, nx:]
        Qux, Quu = Qm[..., nx:, :nx], Qm[..., nx:, nx:]
        qx, qu = q[..., :nx], q[..., nx:]
        Quu_r = Quu if reg is None else Quu + reg.view(-1, 1, 1) * eye_u
        if bounds is not None:
            warm = None if warm_k is None else warm_k[t]
            res = solve_box_qp(Quu_r, qu, bounds[0][t], bounds[1][t], warm, settings)
            kt, st = res.delta, res.side
        else:
            st = side[t] if side is not None else torch.zeros_like(qu, dtype=torch.int8)
            kt = None
        free = st == 0
        Lf, info = torch.linalg.cholesky_ex(masked_matrix(Quu_r, free))
        ok = ok & (info == 0)
        fmask = free.to(g.dtype)
        if kt is None:
            tgt = target[t] if target is not None else torch.zeros_like(qu)
            kc = tgt * (1.0 - fmask)
            kt = kc - fmask * torch.cholesky_solve((qu + _mv(Quu, kc)).unsqueeze(-1), Lf).squeeze(
                -1
            )
        Kt = -torch.cholesky_solve(fmask.unsqueeze(-1) * Qux, Lf)
        KtT_Quu = Kt.mT @ Quu
        V = Qxx + KtT_Quu @ Kt + Kt.mT @ Qux + Qxu @ Kt
        V = 0.5 * (V + V.mT)
        v = qx + _mv(KtT_Quu, kt) + _mv(Kt.mT, qu) + _mv(Qxu, kt)
        dV1 = dV1 + (kt * qu).sum(-1)
        dV2 = dV2 + 0.5 * (kt * _mv(Quu, kt)).sum(-1)
        Ks.append(Kt)
        ks.append(kt)
        sides.append(st)
    return Gains(
        torch.stack(Ks[::-1]), torch.stack(ks[::-1]), torch.stack(sides[::-1]), dV1, dV2, ok
    )


def forward_pass(
    body: RigidBody,
    x_init: Tensor,
    x_bar: Tensor,
    v_bar: Tensor,
    gains: Gains,
    alpha: Tensor,
    mix: Tensor,
    lower: Tensor,
    upper: Tensor,
) -> tuple[Tensor, Tensor]:
    """Closed-loop rollout ``v_k = clamp(v̄_k + α k_k + K_k (x_k − x̄_k))`` for several α.

    Args:
        body: model parameters (batch B).
        x_init: (B, 12).
        x_bar: (N+1, B, 12) nominal states.
        v_bar: (N, B, 4) nominal controls.
        gains: from :func:`backward_pass`.
        alpha: (A, B) or (A, 1) step lengths, evaluated as one batch.
        mix: (4, 4) M.
        lower: (B, 4), upper: (B, 4) box on v.

    Returns:
        x (A, N+1, B, 12), v (A, N, B, 4).
    """
    # alpha: (A, B|1) -> (A, B, 1)
    a = alpha.unsqueeze(-1)
    xt = x_init.expand(a.shape[0], *x_init.shape)
    xs = [xt]
    vs = []
    for t in range(v_bar.shape[0]):
        dx = xt - x_bar[t]
        vt = v_bar[t] + a * gains.k[t] + _mv(gains.K[t], dx)
        vt = torch.clamp(vt, lower, upper)
        xt = step(xt, to_wrench(vt, mix), body)
        xs.append(xt)
        vs.append(vt)
    return torch.stack(xs, 1), torch.stack(vs, 1)


__all__ = ["Gains", "backward_pass", "forward_pass"]
