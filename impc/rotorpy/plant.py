"""Closed loop in RotorPy: our 50 Hz controllers and estimators on RotorPy's vehicle.

Per 50 Hz control period the controller sees the onboard estimate, returns ``[T, τ]``; it is
handed to RotorPy as ``cmd_ctbm`` (collective thrust and body moments: RotorPy allocates
them to rotor speeds, clips them to its limits and lags them by ``tau_m``) and held; RotorPy's
dynamics are stepped at 1 kHz (:class:`~impc.rotorpy.physics.RotorPyPhysics`) in the
flight's wind (:mod:`impc.rotorpy.wind`); the IMU (:mod:`impc.rotorpy.imu`) samples
the truth at 200 Hz and feeds the estimator. A flight whose tilt exceeds 60° or that reaches
the ground is lost and frozen, as in our simulator.

Not carried over from our simulator, on purpose (RotorPy is the independent model): our
input noise and 1 kHz attitude noise, our drag equation and its centre-of-pressure torque.
:func:`fly_rotorpy` returns our :class:`~impc.sim.simulator.SimResult`, so every metric and
figure of the evaluation applies unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np
import numpy.typing as npt
import torch

from impc.dynamics.rotation import quat_to_matrix
from impc.estimation.strapdown_fast import FastStrapdown
from impc.rotorpy.imu import imu_bank
from impc.rotorpy.physics import RotorPyPhysics, hover_state
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2, Airframe
from impc.rotorpy.wind import GustWind, RotorPyWind, sample_wind
from impc.sim.config import FlightSpec, ImuSource, SimConfig
from impc.sim.simulator import Controller, EstimatorFactory, SimResult, initial_state

F64 = npt.NDArray[np.float64]
WindFactory = Callable[[FlightSpec], RotorPyWind]
"""Builds a flight's RotorPy wind object (default: its scenario's gust, :class:`GustWind`)."""


def scenario_wind(flight: FlightSpec) -> RotorPyWind:
    """The flight's scenario wind (impulse, step, constant or none) as a RotorPy wind."""
    sc = flight.scenario
    return GustWind(sc.wind.profile(), sc.initial_euler_rad[2], sc.duration_s)


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """torch intra-op threads = ``n`` inside the block (RotorPy's small tensor ops run ~5×
    slower on two contended threads than on one)."""
    saved = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(saved)


def _to_ours(s: F64) -> F64:
    """RotorPy states (..., 20) → our truth layout (..., 13) [r, v, q_wxyz, ω]."""
    q = s[..., 6:10]
    return np.concatenate((s[..., 0:6], q[..., 3:4], q[..., 0:3], s[..., 10:13]), -1)


def _aero_wrench(s: F64, vdot: F64, wdot: F64, af: Airframe) -> F64:
    """What RotorPy's aerodynamics added: force in W (…, 3) and torque in B (…, 3).

    The total force and moment (from v̇, ω̇) less gravity, rotor thrust and rotor moments.
    """
    p = af.quad_params
    J = np.array(
        [
            [p["Ixx"], p["Ixy"], p["Ixz"]],
            [p["Ixy"], p["Iyy"], p["Iyz"]],
            [p["Ixz"], p["Iyz"], p["Izz"]],
        ]
    )
    x, y, z, w = (s[..., 6 + i] for i in range(4))
    b3 = np.stack((2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)), -1)
    f_rot = p["k_eta"] * s[..., 16:20] ** 2  # (…, 4)
    force = p["mass"] * (vdot + np.array([0.0, 0.0, ROTORPY_GRAVITY_M_S2]))
    force -= f_rot.sum(-1, keepdims=True) * b3
    pos = np.array([np.asarray(r) for r in p["rotor_pos"].values()])  # (4, 3)
    tau_rot = np.stack(
        (
            f_rot @ pos[:, 1],
            -(f_rot @ pos[:, 0]),
            (p["k_m"] * s[..., 16:20] ** 2) @ np.asarray(p["rotor_directions"], dtype=np.float64),
        ),
        -1,
    )
    omega = s[..., 10:13]
    torque = wdot @ J.T + np.cross(omega, omega @ J.T) - tau_rot
    return np.concatenate((force, torque), -1)


def fly_rotorpy(
    flights: Sequence[FlightSpec],
    controller: Controller,
    af: Airframe,
    config: SimConfig | None = None,
    imu: ImuSource = ImuSource.ROTORPY,
    estimator: EstimatorFactory | None = None,
    wind: WindFactory = scenario_wind,
    progress: Callable[[int], None] | None = None,
) -> SimResult:
    """Fly ``flights`` together in RotorPy under ``controller`` and record them.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        controller: the controller (reset to the batch size here).
        af: the airframe (RotorPy parameters; its ``vehicle`` is only described).
        config: rates, IMU noise, IMU unit, lost-control tilt; its input and attitude noise
            and drag parameters are ours and not used here.
        imu: RotorPy's IMU at Epson grade, or our Epson model (:mod:`impc.rotorpy.imu`).
        estimator: builds the onboard estimator (default: classic strapdown integrator).
        wind: builds each flight's RotorPy wind object (drawn from stream 3 of its seed).
        progress: called with the number of control periods done, after each period.
    """
    cfg = config or SimConfig()
    durations = {f.scenario.duration_s for f in flights}
    if not flights or len(durations) != 1:
        raise ValueError(f"flights: need a non-empty batch of one duration, got {durations}")
    B, dt = len(flights), cfg.physics_dt_s
    n_ctrl = round(durations.pop() * cfg.control_rate_hz)
    n_sub, n_rec = cfg.steps_per_imu, cfg.imu_per_control
    n_imu, n_phys = n_ctrl * n_rec, n_ctrl * n_rec * n_sub
    s0_ours = np.stack([initial_state(f.scenario) for f in flights])  # [r, v, q_wxyz, ω]
    q_xyzw = np.concatenate((s0_ours[:, 7:10], s0_ours[:, 6:7]), -1)
    seeds = [f.seed for f in flights]
    winds = np.stack(
        [sample_wind(wind(f), LegacyStream(stream_seed(f.seed, 3)), n_phys, dt) for f in flights]
    )  # (B, n_phys, 3)
    sensors = imu_bank(imu, seeds, cfg.imu, cfg.imu_unit_seed, cfg.imu_rate_hz, cfg.noise_free)
    R0 = quat_to_matrix(torch.from_numpy(s0_ours[:, 6:10])).numpy()
    make = estimator or (lambda R, v, p: FastStrapdown(R, v, p))
    est = make(R0, np.zeros((B, 3)), s0_ours[:, 0:3].copy())
    rec = np.empty((B, n_imu + 1, 20))
    acc = np.empty((B, n_imu + 1, 6))
    gyro, accel = np.empty((B, n_imu, 3)), np.empty((B, n_imu, 3))
    est_log, ctrl_log = np.empty((B, n_ctrl, 12)), np.empty((B, n_ctrl, 4))
    alive, lost_t = np.ones(B, dtype=np.bool_), np.full(B, np.nan)
    cos_lost = math.cos(math.radians(cfg.lost_tilt_deg))
    hover = np.array([af.quad_params["mass"] * ROTORPY_GRAVITY_M_S2, 0.0, 0.0, 0.0])
    controller.reset(B)
    with torch_threads(1):
        phys = RotorPyPhysics(af.quad_params, hover_state(s0_ours[:, 0:3], q_xyzw, af.quad_params))
        s, vd, wd = phys.sample()
        rec[:, 0], acc[:, 0] = s, np.concatenate((vd, wd), -1)
        for k in range(n_ctrl):
            x_est = np.where(alive[:, None], est.state12(), 0.0)
            u = controller(k / cfg.control_rate_hz, torch.from_numpy(x_est))
            u_np = u.detach().to(torch.float64).numpy().copy()
            if not np.isfinite(u_np).all():
                raise ValueError(
                    f"controller: non-finite wrench at t = {k / cfg.control_rate_hz} s"
                )
            u_np[~alive] = hover
            est_log[:, k], ctrl_log[:, k] = x_est, u_np
            phys.command(u_np[:, 0], u_np[:, 1:4])
            frozen = phys.s.numpy().copy()
            for j in range(n_rec):
                for i in range(n_sub):
                    step = (k * n_rec + j) * n_sub + i
                    phys.step(dt, winds[:, step])
                phys.freeze(~alive, frozen)
                s, vd, wd = phys.sample()
                i_rec = k * n_rec + j + 1
                rec[:, i_rec], acc[:, i_rec] = s, np.concatenate((vd, wd), -1)
            sl = slice(k * n_rec + 1, (k + 1) * n_rec + 1)
            g, a = sensors.measure(
                rec[:, sl, 6:10], rec[:, sl, 10:13], acc[:, sl, 0:3], acc[:, sl, 3:6]
            )
            gyro[:, sl.start - 1 : sl.stop - 1], accel[:, sl.start - 1 : sl.stop - 1] = g, a
            est.update_block(np.ascontiguousarray(g), np.ascontiguousarray(a), 1 / cfg.imu_rate_hz)
            q = rec[:, sl.stop - 1, 6:10]
            cos_tilt = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)
            newly = alive & ((cos_tilt < cos_lost) | (rec[:, sl.stop - 1, 2] <= 0.0))
            lost_t[newly] = (k + 1) / cfg.control_rate_hz
            alive &= ~newly
            if progress is not None:
                progress(k + 1)
    t_gt = np.arange(n_imu + 1, dtype=np.int64) * round(1e9 / cfg.imu_rate_hz)
    dist = _aero_wrench(rec[:, 1:], acc[:, 1:, 0:3], acc[:, 1:, 3:6], af)
    dist[~alive] = np.where(np.isfinite(dist[~alive]), dist[~alive], 0.0)
    return SimResult(
        t_gt_ns=t_gt,
        t_imu_ns=t_gt[1:].copy(),
        t_ctrl_ns=np.arange(n_ctrl, dtype=np.int64) * round(1e9 / cfg.control_rate_hz),
        gt_state=_to_ours(rec),
        gyro_rad_s=gyro,
        accel_m_s2=accel,
        estimate=est_log,
        control=ctrl_log,
        disturbance=dist,
        lost=~alive,
        lost_time_s=lost_t,
        gyro_cov=sensors.gyro_cov,
        accel_cov=sensors.accel_cov,
    )


__all__ = ["WindFactory", "fly_rotorpy", "scenario_wind", "torch_threads"]
