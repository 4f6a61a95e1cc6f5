r"""Differentiable MPC for quadrotor attitude control: the ``nn.Module`` users call.

Each call solves, for a batch of B problems,

.. math::
    \min_{x, u}\ \sum_{k=0}^{N-1} \Delta\mu_k^\top Q_k \Delta\mu_k + p_k^\top\Delta\mu_k
      + \Delta x_N^\top Q_N \Delta x_N + p_N^\top \Delta x_N
    \quad\text{s.t.}\quad x_{k+1} = F_{RK4}(x_k, u_k; m, J),\ x_0 = x_{init},\
    u_k \in \mathcal U,

with :math:`\mathcal U` a box on the rotor thrusts (``limits="rotor"``, :math:`u = M f`,
:math:`f \in [f_{min}, f_{max}]^4`), a box on :math:`[T, \tau]` (``"wrench"``) or none
(``"none"``), by batched box-constrained iLQR (:mod:`impc.control.ilqr`), and returns the
trajectories with gradients chosen by :class:`~impc.control.gradients.GradMode`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import torch
from torch import Tensor, nn

from impc.control.cost import MU_DIM
from impc.control.gradients import ImplicitMPC
from impc.control.hover_pack import HoverPack
from impc.control.ilqr.backend import BACKENDS, Backend, select_backend
from impc.control.ilqr.numba_backend import compact_problem, pack, run_packed
from impc.control.ilqr.result import SolveResult
from impc.control.ilqr.torch_backend import gn_step, solve
from impc.control.mpc_config import LimitMode, MPCConfig
from impc.control.problem import (
    OCPData,
    OCPStatic,
    build_problem,
    hover_reference,
    rollout,
    to_wrench,
)
from impc.control.settings import GradMode
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError


class MPCSolution(NamedTuple):
    """Solution of a batch of MPC problems.

    Attributes:
        x: (B, N+1, 12) predicted states, x[:, 0] = x_init.
        u: (B, N, 4) wrench inputs [T, τ].
        rotor_thrust_n: (B, N, 4) rotor thrusts M⁻¹u, N.
        cost: (B,) objective value.
        converged: (B,) whether the solver met its tolerance.
        iterations: iLQR iterations of the solve.
    """

    x: Tensor
    u: Tensor
    rotor_thrust_n: Tensor
    cost: Tensor
    converged: Tensor
    iterations: int

    @property
    def first_action(self) -> Tensor:
        """(B, 4) the wrench to apply now."""
        return self.u[:, 0]


class _Constants(NamedTuple):
    """What :meth:`MPC.forward` builds from its config alone, for one (dtype, device, B)."""

    config: MPCConfig  # the config they were built from (a replaced config rebuilds them)
    Q: Tensor
    p: Tensor
    Q_N: Tensor
    p_N: Tensor  # noqa: N815
    mix: Tensor
    lower: Tensor
    upper: Tensor
    mixer_inverse: Tensor


def _check(name: str, t: Tensor, shapes: tuple[tuple[int, ...], ...]) -> None:
    if tuple(t.shape) not in shapes:
        raise ValueError(f"{name}: expected shape one of {list(shapes)}, got {tuple(t.shape)}")
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name}: contains non-finite values")


class MPC(nn.Module):
    """Batched, box-constrained, differentiable MPC on the RK4 quadrotor model.

    Args:
        vehicle: rotor layout and limits (mass and inertia come with each call).
        config: :class:`MPCConfig`.

    Example:
        >>> mpc = MPC(VehicleParams())
        >>> x0 = torch.zeros(1, 12, dtype=torch.float64); x0[:, 3:6] = 0.2
        >>> sol = mpc(x0, torch.tensor(1.5, dtype=torch.float64),
        ...           torch.diag(torch.tensor([0.029125, 0.029125, 0.055225])).double())
        >>> sol.first_action.shape
        torch.Size([1, 4])
    """

    def __init__(self, vehicle: VehicleParams | None = None, config: MPCConfig | None = None):
        super().__init__()
        self.vehicle = vehicle if vehicle is not None else VehicleParams()
        self.config = config if config is not None else MPCConfig()
        veh = self.vehicle
        if not veh.rotor_thrust_min_n <= veh.rotor_thrust_max_n:
            raise ValueError("vehicle: rotor_thrust_min_n exceeds rotor_thrust_max_n")
        self._mixer = mixer_matrix(veh, torch.float64)
        self._v_prev: Tensor | None = None
        self.last_result: SolveResult | None = None
        # Per (dtype, device): what forward would rebuild from the same constants at every
        # call (cost matrices, bounds, the mixer's inverse). Same operations on the same
        # values, so the same bytes; it saves ~0.3 ms of a ~3 ms closed-loop call at B = 4.
        self._constants: dict[tuple[torch.dtype, torch.device, int], _Constants] = {}
        self._hover: HoverPack | None = None  # the last numba hover call's packed problem

    def reset(self) -> None:
        """Forget the warm start (call between independent episodes)."""
        self._v_prev = None

    def _bounds(self, B: int, dtype: torch.dtype, device: torch.device) -> tuple[Tensor, ...]:
        cfg, veh = self.config, self.vehicle
        M = self._mixer.to(dtype=dtype, device=device)
        fmin, fmax = veh.rotor_thrust_min_n, veh.rotor_thrust_max_n
        if cfg.limits == "rotor":
            lo = torch.full((4,), fmin, dtype=dtype, device=device)
            hi = torch.full((4,), fmax, dtype=dtype, device=device)
        else:
            if cfg.limits == "none":
                lo = torch.full((4,), -math.inf, dtype=dtype, device=device)
                hi = torch.full((4,), math.inf, dtype=dtype, device=device)
            elif cfg.wrench_min is not None and cfg.wrench_max is not None:
                lo = torch.tensor(cfg.wrench_min, dtype=dtype, device=device)
                hi = torch.tensor(cfg.wrench_max, dtype=dtype, device=device)
            else:
                lo = torch.minimum(M * fmin, M * fmax).sum(-1)
                hi = torch.maximum(M * fmin, M * fmax).sum(-1)
            M = torch.eye(4, dtype=dtype, device=device)
        return M, lo.expand(B, 4), hi.expand(B, 4)

    def prepare(
        self,
        x_init: Tensor,
        mass_kg: Tensor,
        inertia_kgm2: Tensor,
        x_ref: Tensor | None = None,
        u_ref: Tensor | None = None,
        Q: Tensor | None = None,
        p: Tensor | None = None,
        Q_N: Tensor | None = None,
        p_N: Tensor | None = None,
    ) -> tuple[OCPData, OCPStatic, _Constants]:
        """:meth:`forward`'s checked problem (data, static part, constants), before the solve.

        Raises ValueError and ImpcError as :meth:`forward` does.
        """
        cfg = self.config
        N = cfg.horizon
        if x_init.dim() != 2 or x_init.shape[-1] != 12:
            raise ValueError(f"x_init: expected shape (B, 12), got {tuple(x_init.shape)}")
        B, dt, dev = x_init.shape[0], x_init.dtype, x_init.device
        _check("x_init", x_init, ((B, 12),))
        _check("mass_kg", mass_kg, ((), (B,)))
        _check("inertia_kgm2", inertia_kgm2, ((3, 3), (B, 3, 3)))
        if not bool((mass_kg > 0).all()):
            raise ValueError("mass_kg: must be positive")
        mass = mass_kg.to(dt).expand(B)
        inertia = inertia_kgm2.to(dt).expand(B, 3, 3)
        g = self.vehicle.gravity_m_s2
        hx, hu = hover_reference(x_init, mass, N, g)
        if x_ref is None:
            x_ref = hx
        else:
            _check("x_ref", x_ref, ((B, N + 1, 12), (B, N, 12)))
        if u_ref is None:
            u_ref = hu
        else:
            _check("u_ref", u_ref, ((B, N, 4),))
        k = self._constants_for(B, dt, dev)
        # The defaults are built here, finite and of the right shape: only the caller's
        # arguments are checked.
        Qm, pm, QN, pN = k.Q, k.p, k.Q_N, k.p_N
        if Q is not None:
            Qm = Q
            _check("Q", Qm, ((MU_DIM, MU_DIM), (N, MU_DIM, MU_DIM), (B, N, MU_DIM, MU_DIM)))
        if p is not None:
            pm = p
            _check("p", pm, ((MU_DIM,), (N, MU_DIM), (B, N, MU_DIM)))
        if Q_N is not None:
            QN = Q_N
            _check("Q_N", QN, ((12, 12), (B, 12, 12)))
        if p_N is not None:
            pN = p_N
            _check("p_N", pN, ((12,), (B, 12)))
        M, lo, hi = k.mix, k.lower, k.upper
        self._check_feasible(mass.detach(), M, lo, hi)
        data = OCPData(
            x_init,
            mass,
            inertia,
            Qm.expand(B, N, MU_DIM, MU_DIM),
            pm.expand(B, N, MU_DIM),
            x_ref[:, :N],
            u_ref,
            QN.expand(B, 12, 12),
            pN.expand(B, 12),
            x_ref[:, -1],
        )
        return data, OCPStatic(M, lo, hi, cfg.dt_s, g), k

    def forward(
        self,
        x_init: Tensor,
        mass_kg: Tensor,
        inertia_kgm2: Tensor,
        x_ref: Tensor | None = None,
        u_ref: Tensor | None = None,
        Q: Tensor | None = None,
        p: Tensor | None = None,
        Q_N: Tensor | None = None,
        p_N: Tensor | None = None,
    ) -> MPCSolution:
        """Solve the batch of MPC problems.

        Args:
            x_init: (B, 12) initial states.
            mass_kg: (B,) or () model mass, kg.
            inertia_kgm2: (B, 3, 3) or (3, 3) model inertia, kg·m².
            x_ref: (B, N+1, 12) or (B, N, 12) state reference (None: hover, see
                :func:`hover_reference`); with N entries the last also serves as terminal.
            u_ref: (B, N, 4) wrench reference (None: hover thrust of the model mass).
            Q: (16, 16), (N, 16, 16) or (B, N, 16, 16) stage weights (None: config weights).
            p: (16,), (N, 16) or (B, N, 16) linear stage weights (None: zero).
            Q_N: (12, 12) or (B, 12, 12) terminal weight (None: config weights).
            p_N: (12,) or (B, 12) terminal linear weight (None: zero).

        Returns:
            :class:`MPCSolution` (differentiable per ``config.grad_mode``).

        Raises:
            ValueError: a shape mismatch or non-finite value (the message names the argument).
            ImpcError: infeasible limits (hover thrust outside what the actuators deliver).
        """
        # x_init: (B, 12) -> solution x: (B, N+1, 12), u: (B, N, 4)
        packs = all(a is None for a in (x_ref, u_ref, Q, p, Q_N, p_N)) and self._packs(
            x_init, mass_kg, inertia_kgm2
        )
        res = self._packed_solve(x_init, mass_kg, inertia_kgm2) if packs else None
        if res is not None:  # the last call's problem, at the new state
            k = self._constants_for(x_init.shape[0], x_init.dtype, x_init.device)
            x, v = res.x, res.v
        else:
            data, static, k = self.prepare(
                x_init, mass_kg, inertia_kgm2, x_ref, u_ref, Q, p, Q_N, p_N
            )
            v_init = self._initial_guess(data, static)
            if packs:  # numba_solve, keeping the packed problem for the next call
                self._hover = HoverPack(
                    pack(compact_problem(data, static), v_init, self.config.solver),
                    mass_kg, inertia_kgm2, self.config,
                )  # fmt: skip
                res = run_packed(self._hover.packed)
                x, v = res.x, res.v
            else:
                x, v, res = self._solve(data, static, v_init)  # x, v carry the gradients
        self.last_result = res
        if self.config.warm_start:
            self._v_prev = res.v.detach()
        u = to_wrench(v, k.mix)  # k.mix is the problem's M (prepare builds static from k)
        f = to_wrench(u, k.mixer_inverse)
        return MPCSolution(
            x.transpose(0, 1), u.transpose(0, 1), f.transpose(0, 1), res.cost, res.converged,
            res.iterations,
        )  # fmt: skip

    def _packs(self, x_init: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor) -> bool:
        """Whether a default-reference call runs numba without a gradient, warm-started."""
        cfg = self.config
        if not (cfg.warm_start and x_init.dtype == torch.float64 and x_init.device.type == "cpu"):
            return False
        grad = torch.is_grad_enabled() and any(
            t.requires_grad for t in (x_init, mass_kg, inertia_kgm2)
        )
        return not grad and select_backend(
            cfg.backend, x_init.dtype, x_init.device, False, cfg.grad_mode
        ) == "numba"  # fmt: skip

    def _constants_for(self, B: int, dtype: torch.dtype, device: torch.device) -> _Constants:
        key = (dtype, device, B)
        k = self._constants.get(key)
        if k is None or k.config is not self.config:
            cfg = self.config
            M, lo, hi = self._bounds(B, dtype, device)
            k = _Constants(
                config=cfg,
                Q=cfg.weights.stage_matrix(dtype).to(device),
                p=torch.zeros(MU_DIM, dtype=dtype, device=device),
                Q_N=cfg.weights.terminal_matrix(dtype).to(device),
                p_N=torch.zeros(12, dtype=dtype, device=device),
                mix=M,
                lower=lo,
                upper=hi,
                mixer_inverse=torch.linalg.inv(self._mixer.to(dtype=dtype, device=device)),
            )
            self._constants[key] = k
        return k

    def _check_feasible(self, mass: Tensor, M: Tensor, lo: Tensor, hi: Tensor) -> None:
        hover = mass * self.vehicle.gravity_m_s2
        if self.config.limits == "rotor":
            t_lo, t_hi = 4 * self.vehicle.rotor_thrust_min_n, 4 * self.vehicle.rotor_thrust_max_n
            bad = (hover < t_lo) | (hover > t_hi)
        else:
            bad = (hover < lo[:, 0]) | (hover > hi[:, 0])
        if bool(bad.any()):
            raise ImpcError(
                f"mass_kg: hover thrust {hover[bad][0].item():.3f} N is outside what the actuator "
                f"limits ({self.config.limits}) deliver; hover is infeasible"
            )

    def _warm_start(self, B: int, dtype: torch.dtype) -> Tensor | None:
        """(N, B, 4) the previous solution shifted one step, the last control repeated;
        None without one of this batch size (or with warm starts off)."""
        prev = self._v_prev
        if self.config.warm_start and prev is not None and prev.shape[1] == B:
            return torch.cat((prev[1:], prev[-1:]), 0).to(dtype)
        return None

    def _packed_solve(
        self, x_init: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor
    ) -> SolveResult | None:
        """The solve of the last packed problem at ``x_init``, warm-started; None where this
        call builds another problem or has no warm start."""
        hp = self._hover
        if hp is None or not hp.fits(x_init, mass_kg, inertia_kgm2, self.config):
            return None
        v_init = self._warm_start(x_init.shape[0], x_init.dtype)
        return None if v_init is None else hp.solve(x_init, v_init)

    def _initial_guess(self, data: OCPData, static: OCPStatic) -> Tensor:
        # -> (N, B, 4)
        warm = self._warm_start(data.x_init.shape[0], data.x_init.dtype)
        if warm is not None:
            return warm
        v_ref = torch.linalg.solve(static.mix, data.u_ref.detach().unsqueeze(-1)).squeeze(-1)
        out: Tensor = v_ref.transpose(0, 1).contiguous()
        return out

    def _solve(
        self, data: OCPData, static: OCPStatic, v_init: Tensor
    ) -> tuple[Tensor, Tensor, SolveResult]:
        cfg = self.config
        mode = cfg.grad_mode
        needs_grad = torch.is_grad_enabled() and any(t.requires_grad for t in data)
        name = select_backend(cfg.backend, v_init.dtype, v_init.device, needs_grad, mode)
        solver = BACKENDS[name]
        if not needs_grad:
            with torch.no_grad():
                res = solver(data, static, v_init, cfg.solver)
            return res.x, res.v, res
        if mode is GradMode.IMPLICIT:
            info: dict[str, Any] = {}
            x, v = ImplicitMPC.apply(  # type: ignore[no-untyped-call]
                solver, static, cfg.solver, cfg.exact_hessian, info, v_init, *data
            )
            return x, v, info["result"]
        with torch.no_grad():
            res = solve(
                build_problem(data, static), v_init, cfg.solver, record=mode is GradMode.UNROLL
            )
        problem = build_problem(data, static)
        if mode is GradMode.UNROLL:
            v = v_init
            x = rollout(problem, v)
            for rec in res.history:
                xn, vn = gn_step(problem, x, v, rec.side, rec.alpha, rec.reg)
                m = rec.updated.view(1, -1, 1)
                x, v = torch.where(m, xn, x), torch.where(m, vn, v)
            return x, v, res
        x, v = res.x, res.v
        for _ in range(1 if mode is GradMode.ONE_STEP else cfg.k_steps):
            x, v = gn_step(problem, x, v, res.side)
        return x, v, res


__all__ = ["MPC", "Backend", "LimitMode", "MPCConfig", "MPCSolution", "hover_reference"]
