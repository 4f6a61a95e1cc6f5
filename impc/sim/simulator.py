"""The closed-loop flight simulator: 1 kHz truth, 200 Hz IMU, 50 Hz control (ZOH).

Per control period the controller sees the classic integrator's estimate x^I (or whatever
estimator it carries), returns a wrench ``[T, τ]``; the mixer saturates it to what the
rotors can deliver; the truth is integrated over the period with the paper's input noise
(σ = 1e-4 N / N·m per 1 kHz step) and attitude noise (σ = 8.73e-2 rad/s² angular
acceleration per 1 kHz step); the IMU samples the truth at 200 Hz. A flight whose tilt
exceeds 60° or that reaches the ground is marked lost and frozen from then on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor

from impc.dynamics.mixer import Mixer
from impc.dynamics.rotation import euler_to_quat, quat_to_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.strapdown_fast import FastStrapdown
from impc.sensors.imu import ImuModel, ImuNoiseParams
from impc.sim.rigid_body import STATE_SIZE, step_span
from impc.sim.scenario import Scenario
from impc.sim.wind import AeroParams

F64 = npt.NDArray[np.float64]
_NOISE_CHUNK_S = 1.0


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings.

    Attributes:
        physics_rate_hz: truth integration rate, Hz (paper: 1 kHz).
        imu_rate_hz: IMU sample rate, Hz (paper: 200 Hz); must divide physics_rate_hz.
        control_rate_hz: control rate, Hz (paper: 50 Hz); must divide imu_rate_hz.
        control_noise_std: σ of the zero-mean Gaussian added to [T, τ] at each physics step,
            N and N·m (paper: 1e-4).
        attitude_noise_std_rad_s2: σ of the zero-mean Gaussian angular acceleration added at
            each physics step, rad/s² (paper: 8.73e-2 "into the attitude at 1 kHz"; the paper
            gives no unit, see docs/SIMULATOR.md for why it is an angular acceleration).
        lost_tilt_deg: tilt beyond which a flight counts as lost control, degrees.
        imu_unit_seed: seed of the IMU unit (its fixed part of the turn-on bias).
        noise_free: switch every noise source off (IMU, input, attitude).
        aero: drag parameters of the wind model.
        imu: IMU noise parameters.
    """

    physics_rate_hz: float = 1000.0
    imu_rate_hz: float = 200.0
    control_rate_hz: float = 50.0
    control_noise_std: float = 1e-4
    attitude_noise_std_rad_s2: float = 8.73e-2
    lost_tilt_deg: float = 60.0
    imu_unit_seed: int = 0
    noise_free: bool = False
    aero: AeroParams = field(default_factory=AeroParams)
    imu: ImuNoiseParams = field(default_factory=ImuNoiseParams)

    def __post_init__(self) -> None:
        for name in ("physics_rate_hz", "imu_rate_hz", "control_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        _ratio("imu_rate_hz", self.physics_rate_hz, self.imu_rate_hz)
        _ratio("control_rate_hz", self.imu_rate_hz, self.control_rate_hz)
        for name in ("control_noise_std", "attitude_noise_std_rad_s2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not 0 < self.lost_tilt_deg < 180:
            raise ValueError(f"lost_tilt_deg must lie in (0, 180), got {self.lost_tilt_deg}")

    @property
    def physics_dt_s(self) -> float:
        """Physics step, s."""
        return 1.0 / self.physics_rate_hz

    @property
    def steps_per_imu(self) -> int:
        """Physics steps per IMU sample."""
        return round(self.physics_rate_hz / self.imu_rate_hz)

    @property
    def imu_per_control(self) -> int:
        """IMU samples per control period."""
        return round(self.imu_rate_hz / self.control_rate_hz)


def _ratio(name: str, fast: float, slow: float) -> None:
    r = fast / slow
    if abs(r - round(r)) > 1e-9 or round(r) < 1:
        raise ValueError(f"{name}: {slow} Hz does not divide {fast} Hz")


class Controller(Protocol):
    """What the simulator flies with: estimate in, wrench command out, at the control rate."""

    def reset(self, batch: int) -> None:
        """Start a new batch of ``batch`` flights (drop warm starts)."""

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Wrench ``[T, τ]`` (B, 4) for estimates ``x_est`` (B, 12) at time ``t_s``."""


@dataclass(frozen=True)
class FlightSpec:
    """One flight to fly: a scenario and its seed (DESIGN §2: one seed per flight)."""

    scenario: Scenario
    seed: int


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


def fly(
    flights: Sequence[FlightSpec],
    controller: Controller,
    vehicle: VehicleParams,
    config: SimConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> SimResult:
    """Fly ``flights`` together (one batch) closed loop and record them.

    All flights of a batch share a duration. Each flight's randomness comes only from its
    seed, so a flight flown in a batch equals the same flight flown alone, bit for bit.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        controller: the controller (reset to the batch size here).
        vehicle: the true vehicle.
        config: simulator settings.
        progress: called with the number of control periods done, after each period.
    """
    cfg = config or SimConfig()
    if not flights:
        raise ValueError("flights: nothing to fly")
    durations = {f.scenario.duration_s for f in flights}
    if len(durations) != 1:
        raise ValueError(f"flights: one batch must share a duration, got {sorted(durations)}")
    B = len(flights)
    duration_s = durations.pop()
    n_ctrl = round(duration_s * cfg.control_rate_hz)
    spc = cfg.steps_per_imu * cfg.imu_per_control  # physics steps per control period
    n_imu = n_ctrl * cfg.imu_per_control
    dt = cfg.physics_dt_s

    mixer = Mixer(vehicle)
    J = np.asarray(vehicle.inertia_kgm2, dtype=np.float64)
    Jinv: F64 = np.linalg.inv(J).astype(np.float64)
    cop = np.asarray(cfg.aero.cop_offset_m, dtype=np.float64)

    state = np.stack([initial_state(f.scenario) for f in flights])
    wind_w = np.zeros((B, 3))
    wind_on = np.zeros((B, 2))
    for b, f in enumerate(flights):
        prof = f.scenario.wind.profile()
        wind_on[b] = prof.window_s(duration_s)
        wind_w[b] = prof.velocity_w(f.scenario.initial_euler_rad[2])
    rngs = [np.random.default_rng(np.random.SeedSequence([f.seed, 0])) for f in flights]
    gens = [
        torch.Generator().manual_seed(int(np.random.SeedSequence([f.seed, 1]).generate_state(1)[0]))
        for f in flights
    ]
    imu = ImuModel(cfg.imu, rate_hz=cfg.imu_rate_hz, generators=gens,
                   unit_seed=cfg.imu_unit_seed, noise_free=cfg.noise_free)  # fmt: skip
    R0 = quat_to_matrix(torch.from_numpy(state[:, 6:10])).numpy()
    est = FastStrapdown(R0, state[:, 3:6], state[:, 0:3], vehicle.gravity_m_s2)
    controller.reset(B)

    gt = np.empty((B, n_imu + 1, STATE_SIZE))
    gt[:, 0] = state
    gyro = np.empty((B, n_imu, 3))
    accel = np.empty((B, n_imu, 3))
    est_log = np.empty((B, n_ctrl, 12))
    ctrl_log = np.empty((B, n_ctrl, 4))
    dist = np.empty((B, n_imu, 6))
    alive = np.ones(B, dtype=np.bool_)
    lost_t = np.full(B, np.nan)
    cos_lost = math.cos(math.radians(cfg.lost_tilt_deg))
    hover = np.array([vehicle.hover_thrust_n, 0.0, 0.0, 0.0])
    chunk = round(_NOISE_CHUNK_S * cfg.physics_rate_hz)
    noise_u = np.zeros((B, chunk, 4))
    noise_w = np.zeros((B, chunk, 3))
    rec_s = np.empty((B, cfg.imu_per_control, STATE_SIZE))
    rec_f = np.empty((B, cfg.imu_per_control, 3))
    rec_d = np.empty((B, cfg.imu_per_control, 6))
    for k in range(n_ctrl):
        step0 = k * spc
        if step0 % chunk == 0 and not cfg.noise_free:
            for b, rng in enumerate(rngs):
                noise_u[b] = cfg.control_noise_std * rng.standard_normal((chunk, 4))
                noise_w[b] = cfg.attitude_noise_std_rad_s2 * rng.standard_normal((chunk, 3))
        x_est = est.state12()
        est_log[:, k] = x_est
        x_in = np.where(alive[:, None], x_est, 0.0)
        u_cmd = controller(k / cfg.control_rate_hz, torch.from_numpy(x_in))
        if not torch.isfinite(u_cmd).all():
            raise ValueError(
                f"controller returned a non-finite command at t = {k / cfg.control_rate_hz:.3f} s"
            )
        u_sat = mixer.saturate(u_cmd.detach().to(torch.float64)).numpy()
        u_sat[~alive] = hover
        ctrl_log[:, k] = u_sat
        off = step0 % chunk
        step_span(
            state, u_sat, step0, spc, dt, vehicle.mass_kg, J, Jinv, vehicle.gravity_m_s2,
            cfg.aero.drag_gain_kg_m, cop, wind_w, wind_on, noise_u[:, off : off + spc],
            noise_w[:, off : off + spc], alive, cfg.steps_per_imu, rec_s, rec_f, rec_d,
        )  # fmt: skip
        i0 = k * cfg.imu_per_control
        i1 = i0 + cfg.imu_per_control
        g_meas, a_meas = imu.measure_sequence(
            torch.from_numpy(rec_s[:, :, 10:13].copy()), torch.from_numpy(rec_f)
        )
        gyro[:, i0:i1] = g_meas.numpy()
        accel[:, i0:i1] = a_meas.numpy()
        est.update_block(gyro[:, i0:i1], accel[:, i0:i1], 1.0 / cfg.imu_rate_hz)
        gt[:, i0 + 1 : i0 + 1 + cfg.imu_per_control] = rec_s
        dist[:, i0 : i0 + cfg.imu_per_control] = rec_d
        q = state[:, 6:10]
        cos_tilt = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        newly = alive & ((cos_tilt < cos_lost) | (state[:, 2] <= 0.0))
        lost_t[newly] = (k + 1) / cfg.control_rate_hz
        alive &= ~newly
        if progress is not None:
            progress(k + 1)

    imu_dt_ns = round(1e9 / cfg.imu_rate_hz)
    ctrl_dt_ns = round(1e9 / cfg.control_rate_hz)
    t_gt = np.arange(n_imu + 1, dtype=np.int64) * imu_dt_ns
    return SimResult(
        t_gt_ns=t_gt,
        t_imu_ns=t_gt[1:].copy(),
        t_ctrl_ns=np.arange(n_ctrl, dtype=np.int64) * ctrl_dt_ns,
        gt_state=gt,
        gyro_rad_s=gyro,
        accel_m_s2=accel,
        estimate=est_log,
        control=ctrl_log,
        disturbance=dist,
        lost=~alive,
        lost_time_s=lost_t,
        gyro_cov=imu.gyro_cov.numpy(),
        accel_cov=imu.accel_cov.numpy(),
    )


__all__ = ["Controller", "FlightSpec", "SimConfig", "SimResult", "fly", "initial_state"]
