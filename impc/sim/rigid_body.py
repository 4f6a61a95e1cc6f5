r"""Truth physics: the quadrotor rigid body on SO(3), integrated at 1 kHz (numba kernels).

The state of one flight is ``s = [r_W (3), v_W (3), q (4, w x y z, body→world), ω_B (3)]``:

.. math::
    \dot r = v,\quad m\dot v = -m g z_W + T R z_B + F_{wind},\quad
    \dot q = \tfrac12 q \otimes (0, \omega),\quad
    J\dot\omega = -\omega\times J\omega + \tau + \tau_{wind} + J\,n_\omega,

integrated with classical RK4 and the quaternion renormalised after every step. ``n_ω`` is
the paper's 1 kHz attitude noise, applied as an angular-acceleration disturbance (rad/s²).
The kernels loop over flights with the same scalar arithmetic for each, so a flight stepped
in a batch equals the same flight stepped alone, bit for bit. The simulator calls
:func:`step_span` once per control period.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from impc.arrays import F64

STATE_SIZE = 13


@njit(cache=True)
def _derivative(
    s: F64, u: F64, mass: float, J: F64, Jinv: F64, g: float, drag_gain: float, cop: F64,
    wind: F64, noise_w: F64, ds: F64, dist: F64,
) -> None:  # fmt: skip
    """Write ds = ṡ (13,) and dist = [F_wind_W (3), τ_wind_B (3)] for one flight."""
    vx, vy, vz = s[3], s[4], s[5]
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qw * qz)
    r02 = 2 * (qx * qz + qw * qy)
    r10 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qw * qx)
    r20 = 2 * (qx * qz - qw * qy)
    r21 = 2 * (qy * qz + qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    # Drag on the airspeed.
    ax_, ay_, az_ = wind[0] - vx, wind[1] - vy, wind[2] - vz
    speed = np.sqrt(ax_ * ax_ + ay_ * ay_ + az_ * az_)
    fx, fy, fz = drag_gain * speed * ax_, drag_gain * speed * ay_, drag_gain * speed * az_
    fbx = r00 * fx + r10 * fy + r20 * fz
    fby = r01 * fx + r11 * fy + r21 * fz
    fbz = r02 * fx + r12 * fy + r22 * fz
    tdx = cop[1] * fbz - cop[2] * fby
    tdy = cop[2] * fbx - cop[0] * fbz
    tdz = cop[0] * fby - cop[1] * fbx
    dist[0], dist[1], dist[2], dist[3], dist[4], dist[5] = fx, fy, fz, tdx, tdy, tdz
    T = u[0]
    ds[0], ds[1], ds[2] = vx, vy, vz
    ds[3] = (T * r02 + fx) / mass
    ds[4] = (T * r12 + fy) / mass
    ds[5] = (T * r22 + fz) / mass - g
    ds[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    ds[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    ds[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    ds[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    jwx = J[0, 0] * wx + J[0, 1] * wy + J[0, 2] * wz
    jwy = J[1, 0] * wx + J[1, 1] * wy + J[1, 2] * wz
    jwz = J[2, 0] * wx + J[2, 1] * wy + J[2, 2] * wz
    mx = u[1] + tdx - (wy * jwz - wz * jwy)
    my = u[2] + tdy - (wz * jwx - wx * jwz)
    mz = u[3] + tdz - (wx * jwy - wy * jwx)
    ds[10] = Jinv[0, 0] * mx + Jinv[0, 1] * my + Jinv[0, 2] * mz + noise_w[0]
    ds[11] = Jinv[1, 0] * mx + Jinv[1, 1] * my + Jinv[1, 2] * mz + noise_w[1]
    ds[12] = Jinv[2, 0] * mx + Jinv[2, 1] * my + Jinv[2, 2] * mz + noise_w[2]


@njit(cache=True)
def _rk4(
    s: F64, u: F64, dt: float, mass: float, J: F64, Jinv: F64, g: float, drag_gain: float,
    cop: F64, wind: F64, noise_w: F64, dist: F64, scratch: F64,
) -> None:  # fmt: skip
    """Advance one flight's state ``s`` in place by one RK4 step; ``dist`` gets the wrench.

    ``scratch`` is a (6, 13) work array (k1..k4, a temporary state, the discarded wrench).
    """
    k1 = scratch[0]
    k2 = scratch[1]
    k3 = scratch[2]
    k4 = scratch[3]
    tmp = scratch[4]
    d = scratch[5, :6]
    _derivative(s, u, mass, J, Jinv, g, drag_gain, cop, wind, noise_w, k1, dist)
    for i in range(STATE_SIZE):
        tmp[i] = s[i] + 0.5 * dt * k1[i]
    _derivative(tmp, u, mass, J, Jinv, g, drag_gain, cop, wind, noise_w, k2, d)
    for i in range(STATE_SIZE):
        tmp[i] = s[i] + 0.5 * dt * k2[i]
    _derivative(tmp, u, mass, J, Jinv, g, drag_gain, cop, wind, noise_w, k3, d)
    for i in range(STATE_SIZE):
        tmp[i] = s[i] + dt * k3[i]
    _derivative(tmp, u, mass, J, Jinv, g, drag_gain, cop, wind, noise_w, k4, d)
    for i in range(STATE_SIZE):
        s[i] = s[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    n = np.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
    for i in range(6, 10):
        s[i] = s[i] / n


@njit(cache=True)
def _step_flight(
    b: int,
    state: F64, u: F64, step0: int, n_steps: int, dt: float, mass: float, J: F64, Jinv: F64,
    g: float, drag_gain: float, cop: F64, wind_w: F64, wind_on: F64, still_air_drag: bool,
    u_noise: F64, w_noise: F64, alive: npt.NDArray[np.bool_], rec_every: int, rec_state: F64,
    rec_force_b: F64, rec_dist: F64,
) -> None:  # fmt: skip
    """Flight ``b`` of :func:`step_span`: the same arithmetic whichever driver runs it."""
    ua = np.empty(4)
    wind = np.empty(3)
    dist = np.empty(6)
    zero = np.zeros(3)
    scratch = np.empty((6, STATE_SIZE))
    ds = np.empty(STATE_SIZE)
    s = state[b]
    if not alive[b]:
        for j in range(rec_state.shape[1]):
            for i in range(STATE_SIZE):
                rec_state[b, j, i] = s[i]
            rec_force_b[b, j] = 0.0
            rec_dist[b, j] = 0.0
        return
    for k in range(n_steps):
        t = (step0 + k) * dt
        active = wind_on[b, 0] <= t < wind_on[b, 1]
        for i in range(3):
            wind[i] = wind_w[b, i] if active else 0.0
        gain = drag_gain if (active or still_air_drag) else 0.0
        for i in range(4):
            ua[i] = u[b, i] + u_noise[b, k, i]
        _rk4(s, ua, dt, mass, J, Jinv, g, gain, cop, wind, w_noise[b, k], dist, scratch)
        if (k + 1) % rec_every == 0:
            j = (k + 1) // rec_every - 1
            _derivative(s, ua, mass, J, Jinv, g, gain, cop, wind, zero, ds, dist)
            qw, qx, qy, qz = s[6], s[7], s[8], s[9]
            # specific force = R^T (a + g z_W)
            ax, ay, az = ds[3], ds[4], ds[5] + g
            rec_force_b[b, j, 0] = (
                (1 - 2 * (qy * qy + qz * qz)) * ax
                + 2 * (qx * qy + qw * qz) * ay
                + 2 * (qx * qz - qw * qy) * az
            )
            rec_force_b[b, j, 1] = (
                2 * (qx * qy - qw * qz) * ax
                + (1 - 2 * (qx * qx + qz * qz)) * ay
                + 2 * (qy * qz + qw * qx) * az
            )
            rec_force_b[b, j, 2] = (
                2 * (qx * qz + qw * qy) * ax
                + 2 * (qy * qz - qw * qx) * ay
                + (1 - 2 * (qx * qx + qy * qy)) * az
            )
            for i in range(STATE_SIZE):
                rec_state[b, j, i] = s[i]
            for i in range(6):
                rec_dist[b, j, i] = dist[i]


@njit(cache=True)
def _span_serial(args: tuple) -> None:  # type: ignore[type-arg]
    """:func:`step_span`'s flights one after the other (``args``: its arguments, in order)."""
    for b in range(args[0].shape[0]):
        _step_flight(b, *args)


@njit(cache=True, parallel=True)
def _span_parallel(args: tuple) -> None:  # type: ignore[type-arg]
    """:func:`step_span`'s flights on numba's threads (each thread whole flights)."""
    for b in prange(args[0].shape[0]):
        _step_flight(b, *args)


#: Flights from which :func:`step_span` runs on numba's threads. Below it one thread is
#: faster: between two calls the pool falls asleep, and waking it costs more than it saves on
#: a few flights (a flight's control period, 20 physics steps, is ~8 µs of arithmetic). In
#: the simulator loop on 2 cores one thread took 0.42 against 0.60 ms per step at 16
#: flights, about the same at 24–32, and was slower from 48 (``benchmarks/sim_bench.py
#: --span``, benchmarks/RESULTS.md).
PARALLEL_MIN_FLIGHTS = 32


def step_span(
    state: F64, u: F64, step0: int, n_steps: int, dt: float, mass: float, J: F64, Jinv: F64,
    g: float, drag_gain: float, cop: F64, wind_w: F64, wind_on: F64, still_air_drag: bool,
    u_noise: F64, w_noise: F64, alive: npt.NDArray[np.bool_], rec_every: int, rec_state: F64,
    rec_force_b: F64, rec_dist: F64,
) -> None:  # fmt: skip
    """Integrate every flight over ``n_steps`` physics steps with the input held (ZOH).

    Args:
        state: (B, 13) truth state, advanced in place.
        u: (B, 4) wrench ``[T, τ]`` the rotors deliver this control period.
        step0: index of the first physics step (time = (step0 + k) · dt).
        n_steps: physics steps in this span.
        dt: physics step, s.
        mass, J, Jinv, g: vehicle truth (kg, kg·m² (3, 3), its inverse, m/s²).
        drag_gain: ½ C_d ρ A, kg/m; cop: (3,) centre-of-pressure offset in B, m.
        wind_w: (B, 3) wind velocity while active, m/s; wind_on: (B, 2) active window [s).
        still_air_drag: apply the drag outside the wind window too (on the vehicle's own
            velocity); False: drag acts only while a gust blows, as in the paper's §4.1.
        u_noise: (B, n_steps, 4) additive input noise per step (N, N·m).
        w_noise: (B, n_steps, 3) angular-acceleration noise per step, rad/s².
        alive: (B,) flights to integrate; the others (lost control) are held frozen.
        rec_every: record after every ``rec_every``-th step (e.g. 5 for 200 Hz at 1 kHz).
        rec_state: (B, n_steps // rec_every, 13) state after each recorded step.
        rec_force_b: (B, n_rec, 3) specific force in B at each recorded instant, m/s².
        rec_dist: (B, n_rec, 6) wind force (W) and torque (B) at each recorded instant.
    """
    kernel = _span_parallel if state.shape[0] >= PARALLEL_MIN_FLIGHTS else _span_serial
    kernel((
        state, u, step0, n_steps, dt, mass, J, Jinv, g, drag_gain, cop, wind_w, wind_on,
        still_air_drag, u_noise, w_noise, alive, rec_every, rec_state, rec_force_b, rec_dist,
    ))  # fmt: skip


__all__ = ["PARALLEL_MIN_FLIGHTS", "STATE_SIZE", "step_span"]
