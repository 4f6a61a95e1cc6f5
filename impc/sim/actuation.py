"""Motor lag and control delay at the physics rate: what the rotors deliver, step by step.

A vehicle's ``control_delay_s`` holds each command back by ``d`` physics steps (a FIFO of the
per-step commands; ``d`` = the delay rounded to whole steps) and its
``motor_time_constant_s`` τ lags the rotor thrusts to first order, exactly discretised at the
physics step Δt::

    f[k] = f[k-1] + α (f_cmd[k - d] - f[k-1]),   α = 1 - exp(-Δt / τ)

so a step command reaches 1 - e⁻¹ = 63 % after τ. The lag is written on the wrench ``[T, τ]``:
the mixer is linear and every rotor has the same τ, so lagging the four rotor thrusts and
mixing them is the same as lagging the mixed wrench, and a lagged saturated command stays
within the rotor limits (a convex combination of feasible thrusts). Both start at the
``initial`` wrench (the plant's hover: the rotors are spinning when a flight starts).

A vehicle with neither (the Iris of the default study) never builds :class:`Actuators`: its
plant (:class:`~impc.sim.simulator.RigidBodyPlant`) holds the command over the period as it
always did.
"""

from __future__ import annotations

import math

import numpy as np

from impc.arrays import F64


def delay_steps(control_delay_s: float, physics_dt_s: float) -> int:
    """The control delay in whole physics steps (rounded)."""
    return round(control_delay_s / physics_dt_s)


class Actuators:
    """The delay line and the motor lag of B vehicles.

    Args:
        motor_time_constant_s: τ of the first-order lag, s (0: none).
        control_delay_s: delay from a command to the rotors, s (0: none).
        physics_dt_s: the physics step Δt, s.
        initial: (B, 4) wrench the rotors deliver, and the delay line holds, at t = 0.
    """

    def __init__(
        self,
        motor_time_constant_s: float,
        control_delay_s: float,
        physics_dt_s: float,
        initial: F64,
    ) -> None:
        tau = motor_time_constant_s
        self.alpha = 1.0 if tau == 0.0 else -math.expm1(-physics_dt_s / tau)
        self.delay = delay_steps(control_delay_s, physics_dt_s)
        init = np.array(initial, dtype=np.float64)
        self.delivered: F64 = init.copy()
        self._queue: F64 = np.repeat(init[:, None, :], self.delay, axis=1)

    def span(self, command: F64, n_steps: int) -> F64:
        """(B, n_steps, 4) wrench the rotors deliver at each step while ``command`` (B, 4)
        is held for ``n_steps`` physics steps."""
        held = np.repeat(np.asarray(command, dtype=np.float64)[:, None, :], n_steps, axis=1)
        line = np.concatenate((self._queue, held), axis=1)
        self._queue = line[:, n_steps:].copy()
        delayed = line[:, :n_steps]
        if self.alpha == 1.0:
            self.delivered = delayed[:, -1].copy()
            return np.ascontiguousarray(delayed)
        out = np.empty_like(delayed)
        f = self.delivered
        for k in range(n_steps):
            f = f + self.alpha * (delayed[:, k] - f)
            out[:, k] = f
        self.delivered = f
        return out


__all__ = ["Actuators", "delay_steps"]
