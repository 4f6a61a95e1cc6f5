r"""Classic strapdown IMU integrator: the "IMU" of IMU+MPC (DESIGN §5), batched torch.

Each sample ``(ω_k, f_k)`` (gyro rad/s, specific force m/s², body FLU) is held constant over
its period ``dt_k`` (zero-order hold) and integrated in W (ENU, z up) from the true initial
state, with ``g_W = (0, 0, −g0)``:

.. math::
    a_k &= R_k f_k + g_W \\
    p_{k+1} &= p_k + v_k\,dt_k + \tfrac12 a_k\,dt_k^2 \\
    v_{k+1} &= v_k + a_k\,dt_k \\
    R_{k+1} &= R_k \operatorname{Exp}(\omega_k\,dt_k)

The specific force is rotated with the attitude at the *start* of the period, as in
on-manifold pre-integration (Forster et al., TRO 2017). The scheme is exact when the body
rate and the world acceleration are constant over a period, in particular for constant body
rate (``R_n = R_0 Exp(ω t)``) and for a constant world acceleration (``p_n = p_0 + v_0 t +
½ a t²``). There is no re-orthonormalisation of ``R``: each step multiplies by an exact
rotation, so in float64 drift stays at rounding level, and the map stays smooth for autograd
(the learned denoiser feeds its corrected samples through here).

Any float dtype and device; every tensor is batched over leading dimensions ``(...)``.
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.dynamics.rotation import matrix_to_euler, so3_exp
from impc.dynamics.state import EULER, GRAVITY_M_S2, OMEGA, POS, STATE_DIM, VEL


def _gravity(like: Tensor, gravity_m_s2: float) -> Tensor:
    """Gravity vector ``(0, 0, −g0)`` in W, (3,), dtype and device of ``like``."""
    return torch.tensor((0.0, 0.0, -gravity_m_s2), dtype=like.dtype, device=like.device)


def _step(
    R: Tensor, v: Tensor, p: Tensor, gyro: Tensor, accel: Tensor, dt: Tensor, g_w: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """One period of the scheme in the module docstring.

    Args:
        R: Attitude body->world, (..., 3, 3).
        v: Velocity in W, (..., 3), m/s.
        p: Position in W, (..., 3), m.
        gyro: Body rate, (..., 3), rad/s.
        accel: Specific force in B, (..., 3), m/s².
        dt: Period, (...) or (), s.
        g_w: Gravity in W, (3,), m/s².

    Returns:
        ``(R, v, p)`` at the end of the period.
    """
    # R: (..., 3, 3); v, p, gyro, accel: (..., 3); dt: (..., 1)
    a = (R @ accel.unsqueeze(-1)).squeeze(-1) + g_w
    p_next = p + v * dt + 0.5 * a * (dt * dt)
    v_next = v + a * dt
    return R @ so3_exp(gyro * dt), v_next, p_next


def _dt_tensor(dt_s: float | Tensor, like: Tensor) -> Tensor:
    """``dt_s`` as a tensor with a trailing axis of 1, on the dtype and device of ``like``."""
    if isinstance(dt_s, Tensor):
        return dt_s.to(dtype=like.dtype, device=like.device).unsqueeze(-1)
    return torch.tensor(float(dt_s), dtype=like.dtype, device=like.device).reshape(1)


def integrate(
    gyro: Tensor,
    accel: Tensor,
    dt_s: float | Tensor,
    R0_wb: Tensor,
    v0_w: Tensor,
    p0_w: Tensor,
    *,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> tuple[Tensor, Tensor, Tensor]:
    """Integrate a whole sequence of IMU samples; the trajectory includes the start.

    The attitude is a sequential product; velocity and position use cumulative sums, so the
    autograd graph stays shallow. Agrees with :class:`StrapdownIntegrator` to rounding.

    Args:
        gyro: Body rates, (..., n, 3), rad/s.
        accel: Specific forces in B, (..., n, 3), m/s².
        dt_s: Sample period, s: a float or a tensor broadcastable to (..., n).
        R0_wb: Initial attitude body->world, (..., 3, 3).
        v0_w: Initial velocity in W, (..., 3), m/s.
        p0_w: Initial position in W, (..., 3), m.
        gravity_m_s2: Magnitude of gravity g0, m/s².

    Returns:
        ``(R, v, p)``: attitudes (..., n+1, 3, 3), velocities (..., n+1, 3) m/s and
        positions (..., n+1, 3) m, index 0 being the initial state.
    """
    # gyro, accel: (..., n, 3); dt: (..., n, 1) or (1,); R0: (..., 3, 3); v0, p0: (..., 3)
    if gyro.shape != accel.shape or gyro.shape[-1] != 3 or gyro.ndim < 2:
        raise ValueError(f"accel: expected the shape of gyro (..., n, 3), got {accel.shape}")
    dt = _dt_tensor(dt_s, gyro)
    dR = so3_exp(gyro * dt)  # (..., n, 3, 3)
    Rs = [R0_wb]
    for k in range(gyro.shape[-2]):
        Rs.append(Rs[-1] @ dR[..., k, :, :])
    R = torch.stack(Rs, -3)  # (..., n+1, 3, 3)
    a = (R[..., :-1, :, :] @ accel.unsqueeze(-1)).squeeze(-1) + _gravity(gyro, gravity_m_s2)
    v0 = v0_w.unsqueeze(-2)
    v = torch.cat((v0, v0 + torch.cumsum(a * dt, -2)), -2)  # (..., n+1, 3)
    dp = v[..., :-1, :] * dt + 0.5 * a * (dt * dt)
    p0 = p0_w.unsqueeze(-2)
    p = torch.cat((p0, p0 + torch.cumsum(dp, -2)), -2)
    return R, v, p


class StrapdownIntegrator:
    """Stateful form of :func:`integrate` for the simulator: update at 200 Hz, read at 50 Hz.

    Args:
        R0_wb: Initial attitude body->world, (..., 3, 3) (the true initial state).
        v0_w: Initial velocity in W, (..., 3), m/s.
        p0_w: Initial position in W, (..., 3), m.
        gravity_m_s2: Magnitude of gravity g0, m/s².
    """

    def __init__(
        self, R0_wb: Tensor, v0_w: Tensor, p0_w: Tensor, *, gravity_m_s2: float = GRAVITY_M_S2
    ) -> None:
        self.gravity_m_s2 = gravity_m_s2
        self.reset(R0_wb, v0_w, p0_w)

    def reset(self, R0_wb: Tensor, v0_w: Tensor, p0_w: Tensor) -> None:
        """Restart from a known state; the reported body rate becomes zero.

        Args:
            R0_wb: Attitude body->world, (..., 3, 3).
            v0_w: Velocity in W, (..., 3), m/s.
            p0_w: Position in W, (..., 3), m.
        """
        # R0_wb: (..., 3, 3); v0_w, p0_w: (..., 3)
        if R0_wb.shape[-2:] != (3, 3) or v0_w.shape != R0_wb.shape[:-1]:
            raise ValueError(f"v0_w: expected {R0_wb.shape[:-1]} for R0_wb {R0_wb.shape}")
        if p0_w.shape != v0_w.shape:
            raise ValueError(f"p0_w: expected {v0_w.shape}, got {p0_w.shape}")
        self._R = R0_wb
        self._v = v0_w
        self._p = p0_w
        self._omega = torch.zeros_like(v0_w)
        self._g_w = _gravity(v0_w, self.gravity_m_s2)

    def update(self, gyro: Tensor, accel: Tensor, dt_s: float | Tensor) -> None:
        """Integrate one IMU sample over its period.

        Args:
            gyro: Body rate, (..., 3), rad/s (raw or denoised; stored as ω_B).
            accel: Specific force in B, (..., 3), m/s².
            dt_s: Period, s: a float or a tensor of the batch shape (...).
        """
        # gyro, accel: (..., 3); dt: (..., 1) or (1,)
        if gyro.shape != self._v.shape or accel.shape != self._v.shape:
            raise ValueError(
                f"gyro/accel: expected {self._v.shape}, got {gyro.shape} and {accel.shape}"
            )
        dt = _dt_tensor(dt_s, self._v)
        self._R, self._v, self._p = _step(self._R, self._v, self._p, gyro, accel, dt, self._g_w)
        self._omega = gyro

    @property
    def rotation(self) -> Tensor:
        """Attitude body->world, (..., 3, 3)."""
        return self._R

    @property
    def velocity(self) -> Tensor:
        """Velocity in W, (..., 3), m/s."""
        return self._v

    @property
    def position(self) -> Tensor:
        """Position in W, (..., 3), m."""
        return self._p

    def state12(self) -> Tensor:
        """The 12-state ``[r_W, (φ, θ, ψ), v_W, ω_B]`` (..., 12) (DESIGN §2).

        ω_B is the last gyro sample as given (no bias correction); zero before any update.
        """
        # x: (..., 12), assembled by the slices of impc.dynamics.state
        parts = (
            (POS, self._p),
            (EULER, matrix_to_euler(self._R)),
            (VEL, self._v),
            (OMEGA, self._omega.to(self._p.dtype)),
        )
        x = torch.cat([t for _, t in sorted(parts, key=lambda st: int(st[0].start))], -1)
        if x.shape[-1] != STATE_DIM:
            raise RuntimeError(f"state12: built {x.shape[-1]} values, layout has {STATE_DIM}")
        return x


__all__ = ["StrapdownIntegrator", "integrate"]
