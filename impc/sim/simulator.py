"""The closed-loop flight simulator: 1 kHz truth, 200 Hz IMU, 50 Hz control (ZOH).

Per control period the controller sees the onboard estimate x^I (by default the classic
strapdown integrator started from the true initial state), returns a wrench ``[T, τ]``; the
mixer saturates it to what the rotors can deliver; the truth is integrated over the period
with the paper's input noise (σ = 1e-4 N / N·m per 1 kHz step) and attitude noise
(σ = 8.73e-2 rad/s² angular acceleration per 1 kHz step); the IMU samples the truth at
200 Hz and feeds the estimator. A flight whose tilt exceeds 60° or that reaches the ground
is marked lost and frozen from then on (its log ends there).

:class:`Simulator` steps one control period at a time (the gymnasium environment uses it);
:func:`fly` runs a whole batch under a :class:`Controller`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor

from impc.dynamics.mixer import Mixer
from impc.dynamics.rotation import euler_to_quat, quat_to_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.strapdown_fast import FastStrapdown
from impc.sensors.imu import ImuModel
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.rigid_body import STATE_SIZE, step_span
from impc.sim.scenario import Scenario

F64 = npt.NDArray[np.float64]
_NOISE_CHUNK_S = 1.0


class Controller(Protocol):
    """What the simulator flies with: estimate in, wrench command out, at the control rate."""

    def reset(self, batch: int) -> None:
        """Start a new batch of ``batch`` flights (drop warm starts)."""

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Wrench ``[T, τ]`` (B, 4) for estimates ``x_est`` (B, 12) at time ``t_s``."""


class Estimator(Protocol):
    """Onboard state estimator fed with raw IMU samples, read at the control rate."""

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Consume (B, n, 3) gyro (rad/s) and accelerometer (m/s²) samples."""

    def state12(self) -> F64:
        """Current estimate (B, 12) in the DESIGN §2 layout."""


EstimatorFactory = Callable[[F64, F64, F64], Estimator]
"""Builds an estimator from the true initial (R0 (B,3,3), v0 (B,3), p0 (B,3))."""


@dataclass
class SimResult:
    """Everything a batch of B flights recorded, numpy float64.

    Time bases (integer ns from the start of the flight): ``t_gt_ns`` (n_gt,) at the IMU
    rate starting at 0; ``t_imu_ns`` (n_imu,) = ``t_gt_ns[1:]``; ``t_ctrl_ns`` (n_ctrl,).
    ``gt_state`` is (B, n_gt, 13) = [r_W, v_W, q_wxyz, ω_B]; ``estimate`` (B, n_ctrl, 12) in
    the DESIGN layout; ``control`` (B, n_ctrl, 4) the saturated wrench commanded;
    ``disturbance`` (B, n_imu, 6) wind force (W) and torque (B); ``lost`` (B,) and
    ``lost_time_s`` (B,) (NaN where control was kept).
    """

    t_gt_ns: npt.NDArray[np.int64]
    t_imu_ns: npt.NDArray[np.int64]
    t_ctrl_ns: npt.NDArray[np.int64]
    gt_state: F64
    gyro_rad_s: F64
    accel_m_s2: F64
    estimate: F64
    control: F64
    disturbance: F64
    lost: npt.NDArray[np.bool_]
    lost_time_s: F64
    gyro_cov: F64
    accel_cov: F64


def initial_state(scenario: Scenario) -> F64:
    """Truth state (13,) at t = 0: at rest at the scenario's position and attitude."""
    q = euler_to_quat(torch.tensor(scenario.initial_euler_rad, dtype=torch.float64)).numpy()
    s = np.zeros(STATE_SIZE)
    s[0:3] = scenario.initial_position_m
    s[6:10] = q / np.linalg.norm(q)
    return s


def _seed_of(seed: int, stream: int) -> int:
    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


class Simulator:
    """B flights stepped together, one control period per :meth:`step`.

    Each flight's randomness comes only from its seed (physics noise: stream 0, IMU: stream
    1), and every per-flight computation is batch invariant, so a flight in a batch equals
    the same flight alone, bit for bit.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        vehicle: the true vehicle.
        config: simulator settings.
        estimator: builds the onboard estimator (default: the classic strapdown integrator).
    """

    def __init__(
        self,
        flights: Sequence[FlightSpec],
        vehicle: VehicleParams,
        config: SimConfig | None = None,
        estimator: EstimatorFactory | None = None,
    ) -> None:
        cfg = config or SimConfig()
        if not flights:
            raise ValueError("flights: nothing to fly")
        durations = {f.scenario.duration_s for f in flights}
        if len(durations) != 1:
            raise ValueError(f"flights: a batch must share one duration, got {sorted(durations)}")
        self.cfg, self.vehicle, self.flights = cfg, vehicle, list(flights)
        B = self.batch_size = len(flights)
        self.duration_s = durations.pop()
        self.n_ctrl = round(self.duration_s * cfg.control_rate_hz)
        self.k = 0
        self._spc = cfg.steps_per_imu * cfg.imu_per_control  # physics steps per period
        n_imu = self.n_ctrl * cfg.imu_per_control
        self._mixer = Mixer(vehicle)
        self._J = np.asarray(vehicle.inertia_kgm2, dtype=np.float64)
        self._Jinv: F64 = np.linalg.inv(self._J).astype(np.float64)
        self._cop = np.asarray(cfg.aero.cop_offset_m, dtype=np.float64)
        self.state = np.stack([initial_state(f.scenario) for f in flights])
        self._wind_w = np.zeros((B, 3))
        self._wind_on = np.zeros((B, 2))
        for b, f in enumerate(flights):
            prof = f.scenario.wind.profile()
            self._wind_on[b] = prof.window_s(self.duration_s)
            self._wind_w[b] = prof.velocity_w(f.scenario.initial_euler_rad[2])
        self._rngs = [np.random.default_rng(_seed_of(f.seed, 0)) for f in flights]
        gens = [np.random.default_rng(_seed_of(f.seed, 1)) for f in flights]
        self.imu = ImuModel(
            cfg.imu, gens, cfg.imu_unit_seed, rate_hz=cfg.imu_rate_hz, noise_free=cfg.noise_free
        )
        R0 = quat_to_matrix(torch.from_numpy(self.state[:, 6:10])).numpy()
        make = estimator or (lambda R, v, p: FastStrapdown(R, v, p, vehicle.gravity_m_s2))
        self.estimator = make(R0, self.state[:, 3:6].copy(), self.state[:, 0:3].copy())
        self.gt = np.empty((B, n_imu + 1, STATE_SIZE))
        self.gt[:, 0] = self.state
        self.gyro = np.empty((B, n_imu, 3))
        self.accel = np.empty((B, n_imu, 3))
        self.est_log = np.empty((B, self.n_ctrl, 12))
        self.ctrl_log = np.empty((B, self.n_ctrl, 4))
        self.dist = np.empty((B, n_imu, 6))
        self.alive = np.ones(B, dtype=np.bool_)
        self.lost_time_s = np.full(B, np.nan)
        self._chunk = round(_NOISE_CHUNK_S * cfg.physics_rate_hz)
        self._noise = np.zeros((B, self._chunk, 7))  # input (4) and attitude (3) noise
        self._imu_chunk = round(_NOISE_CHUNK_S * cfg.imu_rate_hz)
        self._imu_noise = np.zeros((B, self._imu_chunk, 6))
        self._x_est = self.estimator.state12()

    @property
    def t_s(self) -> float:
        """Time of the current control step, s."""
        return self.k / self.cfg.control_rate_hz

    @property
    def done(self) -> bool:
        """Whether the flight duration has been flown."""
        return self.k >= self.n_ctrl

    def estimate(self) -> F64:
        """Onboard estimate (B, 12) at the current control step (lost flights: hover, 0)."""
        return np.where(self.alive[:, None], self._x_est, 0.0)

    def step(self, wrench_cmd: F64) -> F64:
        """Apply a wrench command (B, 4) for one control period; return what was applied."""
        cfg, k, B = self.cfg, self.k, self.batch_size
        if self.done:
            raise RuntimeError("step: the flight duration has already been flown")
        if wrench_cmd.shape != (B, 4) or not np.isfinite(wrench_cmd).all():
            raise ValueError(
                f"wrench_cmd: need finite (B={B}, 4) values at t = {self.t_s:.3f} s, "
                f"got shape {wrench_cmd.shape}"
            )
        step0 = k * self._spc
        off = step0 % self._chunk
        if off == 0 and not cfg.noise_free:
            scale = np.array([cfg.control_noise_std] * 4 + [cfg.attitude_noise_std_rad_s2] * 3)
            for b, rng in enumerate(self._rngs):
                self._noise[b] = scale * rng.standard_normal((self._chunk, 7))
        n_rec = cfg.imu_per_control
        i0, i1 = k * n_rec, (k + 1) * n_rec
        ioff = i0 % self._imu_chunk
        if ioff == 0:
            # IMU errors do not depend on the motion (y = x + e), so a second of them is
            # drawn at once: the same draws, in the same order, whatever the batch size.
            zero = torch.zeros(B, self._imu_chunk, 3, dtype=torch.float64)
            g_err, a_err = self.imu.measure_sequence(zero, zero)
            self._imu_noise = np.concatenate((g_err.numpy(), a_err.numpy()), -1)
        u = self._mixer.saturate(torch.from_numpy(np.ascontiguousarray(wrench_cmd))).numpy()
        u[~self.alive] = (self.vehicle.hover_thrust_n, 0.0, 0.0, 0.0)
        self.est_log[:, k] = self._x_est
        self.ctrl_log[:, k] = u
        rec_s = np.empty((B, n_rec, STATE_SIZE))
        rec_f = np.empty((B, n_rec, 3))
        rec_d = np.empty((B, n_rec, 6))
        v = self.vehicle
        step_span(
            self.state, u, step0, self._spc, cfg.physics_dt_s, v.mass_kg, self._J, self._Jinv,
            v.gravity_m_s2, cfg.aero.drag_gain_kg_m, self._cop, self._wind_w, self._wind_on,
            cfg.aero.still_air_drag,
            np.ascontiguousarray(self._noise[:, off : off + self._spc, 0:4]),
            np.ascontiguousarray(self._noise[:, off : off + self._spc, 4:7]), self.alive,
            cfg.steps_per_imu, rec_s, rec_f, rec_d,
        )  # fmt: skip
        err = self._imu_noise[:, ioff : ioff + n_rec]
        self.gyro[:, i0:i1] = rec_s[:, :, 10:13] + err[..., 0:3]
        self.accel[:, i0:i1] = rec_f + err[..., 3:6]
        self.estimator.update_block(self.gyro[:, i0:i1], self.accel[:, i0:i1], 1 / cfg.imu_rate_hz)
        self._x_est = self.estimator.state12()
        self.gt[:, i0 + 1 : i1 + 1] = rec_s
        self.dist[:, i0:i1] = rec_d
        q = self.state[:, 6:10]
        cos_tilt = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        newly = self.alive & (
            (cos_tilt < math.cos(math.radians(cfg.lost_tilt_deg))) | (self.state[:, 2] <= 0.0)
        )
        self.lost_time_s[newly] = (k + 1) / cfg.control_rate_hz
        self.alive &= ~newly
        self.k += 1
        return u

    def result(self) -> SimResult:
        """The recording so far (complete once :attr:`done`)."""
        cfg = self.cfg
        n_imu = self.k * cfg.imu_per_control
        t_gt = np.arange(n_imu + 1, dtype=np.int64) * round(1e9 / cfg.imu_rate_hz)
        return SimResult(
            t_gt_ns=t_gt,
            t_imu_ns=t_gt[1:].copy(),
            t_ctrl_ns=np.arange(self.k, dtype=np.int64) * round(1e9 / cfg.control_rate_hz),
            gt_state=self.gt[:, : n_imu + 1].copy(),
            gyro_rad_s=self.gyro[:, :n_imu].copy(),
            accel_m_s2=self.accel[:, :n_imu].copy(),
            estimate=self.est_log[:, : self.k].copy(),
            control=self.ctrl_log[:, : self.k].copy(),
            disturbance=self.dist[:, :n_imu].copy(),
            lost=~self.alive,
            lost_time_s=self.lost_time_s.copy(),
            gyro_cov=self.imu.gyro_cov.numpy(),
            accel_cov=self.imu.accel_cov.numpy(),
        )


def fly(
    flights: Sequence[FlightSpec],
    controller: Controller,
    vehicle: VehicleParams,
    config: SimConfig | None = None,
    progress: Callable[[int], None] | None = None,
    estimator: EstimatorFactory | None = None,
) -> SimResult:
    """Fly ``flights`` together (one batch) closed loop under ``controller`` and record them.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        controller: the controller (reset to the batch size here).
        vehicle: the true vehicle.
        config: simulator settings.
        progress: called with the number of control periods done, after each period.
        estimator: builds the onboard estimator (default: classic strapdown integrator).
    """
    sim = Simulator(flights, vehicle, config, estimator)
    controller.reset(sim.batch_size)
    while not sim.done:
        u = controller(sim.t_s, torch.from_numpy(sim.estimate()))
        sim.step(u.detach().to(torch.float64).numpy())
        if progress is not None:
            progress(sim.k)
    return sim.result()


__all__ = [
    "Controller",
    "Estimator",
    "EstimatorFactory",
    "FlightSpec",
    "SimConfig",
    "SimResult",
    "Simulator",
    "fly",
    "initial_state",
]
