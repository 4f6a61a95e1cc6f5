"""The MPC as a closed-loop controller: estimate in, first action out, warm-started.

This is the controller of the IMU+MPC family: :class:`MPCController` holds the dynamics
parameters the controller *believes* (the initial guess, or learned ones) and implements the
simulator's ``Controller`` protocol.

In closed loop every call solves the same hover problem but for the current state: the
weights, the model and the references are fixed by the believed vehicle, and only the
initial state, the held position and the warm start change. Where the numba solver runs
(float64 CPU, no gradient, warm start on), the first call of a batch goes through
:class:`~impc.control.mpc.MPC` and packs its problem for the kernel
(:func:`~impc.control.ilqr.numba_backend.pack`); later calls write the new state into the
packed arrays and run the kernel. They are copies of the same values the module would
rebuild, so the actions are the module's to the bit (a test) at a fraction of the per-call
cost (``benchmarks/mpc_bench.py``).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from impc.arrays import F64
from impc.control.ilqr.backend import select_backend
from impc.control.ilqr.numba_backend import Packed, compact_problem, pack, run_packed
from impc.control.mpc import MPC, MPCConfig, MPCSolution
from impc.control.problem import to_wrench
from impc.dynamics.vehicle import VehicleParams


class MPCController:
    """Receding-horizon MPC toward hover with the believed mass and inertia.

    Args:
        vehicle: the believed vehicle (its mass and inertia go into the model; its rotor
            layout and limits into the constraints).
        config: MPC settings (horizon, dt, weights, limits).
    """

    def __init__(self, vehicle: VehicleParams, config: MPCConfig | None = None) -> None:
        self.vehicle = vehicle
        self.mpc = MPC(vehicle, config)
        self.mass_kg = torch.tensor(vehicle.mass_kg, dtype=torch.float64)
        self.inertia_kgm2 = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64)
        cfg = self.mpc.config
        backend = select_backend(cfg.backend, torch.float64, torch.device("cpu"), False,
                                 cfg.grad_mode)  # fmt: skip
        self._packs = backend == "numba" and cfg.warm_start
        self._packed: Packed | None = None  # this batch's hover problem, packed
        self._mix: Tensor | None = None
        self._v_prev: Tensor | None = None  # (N, B, 4) last solution's controls

    def reset(self, batch: int) -> None:
        """Drop the warm start (a new batch of flights)."""
        self.mpc.reset()
        self._packed = None

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """First optimal wrench ``[T, τ]`` (B, 4) from the estimates (B, 12)."""
        x = x_est.to(torch.float64)
        with torch.no_grad():
            packed = self._packed
            if packed is not None:
                if packed.data[0].shape[0] == x.shape[0]:
                    return self._packed_action(packed, x)
                self.mpc.reset()  # another batch size: its warm start is stale
            sol: MPCSolution = self.mpc(x, self.mass_kg, self.inertia_kgm2)
            if self._packs:
                self._pack(x)
        return sol.first_action

    def _pack(self, x: Tensor) -> None:
        """Pack the hover problem at ``x`` with the last solution's warm start."""
        res = self.mpc.last_result
        assert res is not None
        data, static, _ = self.mpc.prepare(x, self.mass_kg, self.inertia_kgm2)
        p = pack(compact_problem(data, static), res.v, self.mpc.config.solver)
        # Copies: the views of pack may share memory with the caller's tensors.
        self._packed = Packed(tuple(np.array(a) for a in p.data), p.bodies, p.params)  # type: ignore[arg-type]
        self._mix, self._v_prev = static.mix, res.v

    def _packed_action(self, packed: Packed, x: Tensor) -> Tensor:
        x_np: F64 = x.detach().numpy()
        if not np.isfinite(x_np).all():
            raise ValueError("x_init: contains non-finite values")
        x_init, nu_ref, x_ref_N, v_init = (packed.data[i] for i in (0, 3, 6, 10))
        x_init[...] = x_np
        nu_ref[:, :, 0:3] = x_np[:, None, 0:3]  # hover_reference holds the position
        x_ref_N[:, 0:3] = x_np[:, 0:3]
        assert self._v_prev is not None
        assert self._mix is not None
        v_prev = self._v_prev.numpy()  # (N, B, 4): shifted by one step, last one repeated
        v_init[:, :-1] = v_prev[1:].transpose(1, 0, 2)
        v_init[:, -1] = v_prev[-1]
        res = run_packed(packed)
        self.mpc.last_result, self._v_prev = res, res.v
        u: Tensor = to_wrench(res.v, self._mix)
        return u.transpose(0, 1)[:, 0]


__all__ = ["MPCController"]
