r"""RotorPy's batched multirotor, stepped by our fixed-step RK4 through its public ``statedot``.

RotorPy integrates one control step with ``scipy.integrate.solve_ivp`` (``Multirotor``) or
``torchdiffeq`` (``BatchedMultirotor``); at 1 kHz either costs ~1 ms per vehicle-step in
Python. Here its dynamics are RotorPy's — ``BatchedMultirotor.statedot`` gives the
translational and angular accelerations (rotor thrust and yaw moments from the rotor speeds,
parasitic drag, rotor drag, translational lift, flapping, gyroscopic coupling) — and we add
only the kinematics and the motor lag of its state vector
``s = [x (3), v (3), q (4, x y z w), ω (3), wind (3), Ω (4)]``:

.. math::  \dot x = v,\quad \dot q = \tfrac12 G(q)^\top\omega\ \text{(RotorPy's quat\_dot)},
           \quad \dot\Omega = (\operatorname{clip}(\Omega_{cmd}) - \Omega)/\tau_m,

with ``Ω_cmd`` from RotorPy's own ``get_cmd_motor_speeds`` (``cmd_ctbm``: collective thrust
and body moments through its allocation matrix, √(f / k_eta)) and clipped to its rotor speed
limits, exactly as its ``step``. Classical RK4 at a fixed step, the quaternion renormalised
after each step (as RotorPy does). A unit test holds this to RotorPy's own ``Multirotor.step``
(``solve_ivp``) within 1e-6 over 1 s.

RotorPy builds several intermediate tensors with torch's *default* dtype; every call here
runs with float64 as the default (and restores the caller's), so the dynamics are float64.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor

from impc.arrays import F64

STATE_SIZE = 20


@contextmanager
def float64_default() -> Iterator[None]:
    """torch's default dtype is float64 inside the block, and no op records for autograd
    (``torch.inference_mode``: nothing here is differentiated, and RotorPy's model is
    ~100 small ops per derivative whose bookkeeping this skips; same arithmetic)."""
    saved = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        with torch.inference_mode():
            yield
    finally:
        torch.set_default_dtype(saved)


def hover_state(position_m: F64, q_xyzw: F64, quad_params: dict[str, Any]) -> F64:
    """RotorPy state (B, 20) at rest, rotors at the hover speed of RotorPy's g."""
    from rotorpy.vehicles.multirotor import BatchedMultirotor  # noqa: F401 (import check)

    from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2

    B = position_m.shape[0]
    s = np.zeros((B, STATE_SIZE))
    s[:, 0:3] = position_m
    s[:, 6:10] = q_xyzw
    w_hover = np.sqrt(quad_params["mass"] * ROTORPY_GRAVITY_M_S2 / (4 * quad_params["k_eta"]))
    s[:, 16:20] = w_hover
    return s


class RotorPyPhysics:
    """B vehicles of one airframe: RotorPy's dynamics, our fixed-step RK4.

    Args:
        quad_params: RotorPy parameters of the airframe (every vehicle the same).
        state0: (B, 20) initial RotorPy state.
        aero: RotorPy's aerodynamic terms on (``aero=True`` of its model).
    """

    def __init__(self, quad_params: dict[str, Any], state0: F64, aero: bool = True) -> None:
        from rotorpy.vehicles.multirotor import BatchedMultirotor, BatchedMultirotorParams

        B = self.batch_size = state0.shape[0]
        cpu = torch.device("cpu")
        self._idx = torch.arange(B)
        with float64_default():
            params = BatchedMultirotorParams([dict(quad_params) for _ in range(B)], B, cpu)
            self.s = torch.from_numpy(np.array(state0, dtype=np.float64))
            self.model = BatchedMultirotor(
                params, B, self._unpack(self.s), cpu, control_abstraction="cmd_ctbm", aero=aero
            )
        self._inv_tau = 1.0 / params.tau_m.to(torch.float64)  # (B, 1)
        self._w_min, self._w_max = params.rotor_speed_min, params.rotor_speed_max
        self._control: dict[str, Tensor] = {}
        self._w_cmd = self.s[:, 16:20].clone()
        from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2

        self.command(np.full(B, quad_params["mass"] * ROTORPY_GRAVITY_M_S2), np.zeros((B, 3)))

    @staticmethod
    def _unpack(s: Tensor) -> dict[str, Tensor]:
        return {
            "x": s[:, 0:3],
            "v": s[:, 3:6],
            "q": s[:, 6:10],
            "w": s[:, 10:13],
            "wind": s[:, 13:16],
            "rotor_speeds": s[:, 16:20],
        }

    def command(self, thrust_n: F64, moment_nm: F64) -> None:
        """Hold collective thrust (B,) N and body moments (B, 3) N·m (RotorPy ``cmd_ctbm``)."""
        with float64_default():
            self._control = {
                "cmd_thrust": torch.from_numpy(np.ascontiguousarray(thrust_n[:, None])),
                "cmd_moment": torch.from_numpy(np.ascontiguousarray(moment_nm)),
            }
            w = self.model.get_cmd_motor_speeds(self._unpack(self.s), self._control, self._idx)
            self._w_cmd = torch.clip(w, self._w_min, self._w_max)

    def accelerations(self, s: Tensor) -> tuple[Tensor, Tensor]:
        """RotorPy's ``statedot``: (v̇ in W (B, 3), ω̇ in B (B, 3)) at state ``s``."""
        d = self.model.statedot(self._unpack(s), self._control, 0.0, self._idx)
        return d["vdot"], d["wdot"]

    def derivative(self, s: Tensor) -> Tensor:
        """ṡ (B, 20) at ``s`` under the held command (wind held: its rate is 0)."""
        from rotorpy.vehicles.multirotor import quat_dot_torch

        vdot, wdot = self.accelerations(s)
        ds = torch.zeros_like(s)
        ds[:, 0:3] = s[:, 3:6]
        ds[:, 3:6] = vdot
        ds[:, 6:10] = quat_dot_torch(s[:, 6:10], s[:, 10:13])
        ds[:, 10:13] = wdot
        ds[:, 16:20] = self._inv_tau * (self._w_cmd - s[:, 16:20])
        return ds

    def step(self, dt_s: float, wind_w: F64) -> None:
        """Advance every vehicle by one RK4 step of ``dt_s`` in the wind (B, 3) m/s."""
        with float64_default():
            s = self.s.clone()
            s[:, 13:16] = torch.from_numpy(wind_w)
            k1 = self.derivative(s)
            k2 = self.derivative(s + 0.5 * dt_s * k1)
            k3 = self.derivative(s + 0.5 * dt_s * k2)
            k4 = self.derivative(s + dt_s * k3)
            s = s + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            s[:, 6:10] = s[:, 6:10] / torch.linalg.norm(s[:, 6:10], dim=-1, keepdim=True)
            self.s = s

    def sample(self) -> tuple[F64, F64, F64]:
        """(state (B, 20), v̇ (B, 3), ω̇ (B, 3)) now, numpy copies."""
        with float64_default():
            vdot, wdot = self.accelerations(self.s)
        return self.s.numpy().copy(), vdot.numpy().copy(), wdot.numpy().copy()

    def freeze(self, mask: npt.NDArray[np.bool_], frozen: F64) -> None:
        """Hold the vehicles in ``mask`` (B,) at their ``frozen`` (B, 20) states."""
        if mask.any():
            with float64_default():
                self.s[torch.from_numpy(mask)] = torch.from_numpy(frozen[mask])


__all__ = ["STATE_SIZE", "RotorPyPhysics", "float64_default", "hover_state"]
