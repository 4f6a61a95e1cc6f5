"""The closed-loop flight simulator: 1 kHz truth, 200 Hz IMU, 50 Hz control (ZOH).

Per control period the controller sees the onboard estimate x^I (by default the classic
strapdown integrator started from the true initial state), returns a wrench ``[T, τ]``; the
mixer saturates it to what the rotors can deliver; the truth is integrated over the period
with the paper's input noise (σ = 1e-4 N / N·m per 1 kHz step) and attitude noise
(σ = 8.73e-2 rad/s² angular acceleration per 1 kHz step); the IMU samples the truth at
200 Hz and feeds the estimator. A flight whose tilt exceeds 60° or that reaches the ground
is marked lost and frozen from then on (its log ends there). A vehicle with a motor time
constant or a control delay gets its command through :class:`~impc.sim.actuation.Actuators`
(lagged and delayed per physics step); one with neither (the Iris) holds it over the period.

:class:`Simulator` steps one control period at a time (the gymnasium environment uses it);
:func:`fly` runs a whole batch under a :class:`Controller`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext

import numpy as np
import numpy.typing as npt
import torch

from impc.arrays import F64
from impc.dynamics.mixer import Mixer
from impc.dynamics.rotation import euler_to_quat
from impc.dynamics.vehicle import VehicleParams
from impc.sensors.imu import ImuModel
from impc.sim.actuation import Actuators
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.loop import ClosedLoop, fly_plant
from impc.sim.plant import Controller, Estimator, EstimatorFactory, PlantFactory, SimResult
from impc.sim.rigid_body import STATE_SIZE, step_span
from impc.sim.scenario import Scenario

_NOISE_CHUNK_S = 1.0


def initial_state(scenario: Scenario) -> F64:
    """Truth state (13,) at t = 0: at rest at the scenario's position and attitude."""
    q = euler_to_quat(torch.tensor(scenario.initial_euler_rad, dtype=torch.float64)).numpy()
    s = np.zeros(STATE_SIZE)
    s[0:3] = scenario.initial_position_m
    s[6:10] = q / np.linalg.norm(q)
    return s


def _seed_of(seed: int, stream: int) -> int:
    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


class RigidBodyPlant:
    """Our simulator's plant: the rigid body of :mod:`impc.sim.rigid_body` and our IMU model.

    Each flight's randomness comes only from its seed (physics noise: stream 0, IMU: stream
    1), and every per-flight computation is batch invariant, so a flight in a batch equals
    the same flight alone, bit for bit.
    """

    logs_seen_estimate = False

    def __init__(
        self, flights: Sequence[FlightSpec], duration_s: float, vehicle: VehicleParams,
        cfg: SimConfig,
    ) -> None:  # fmt: skip
        self.cfg, self.vehicle = cfg, vehicle
        B = len(flights)
        self._spc = cfg.steps_per_imu * cfg.imu_per_control  # physics steps per period
        n_imu = round(duration_s * cfg.control_rate_hz) * cfg.imu_per_control
        self._mixer = Mixer(vehicle)
        self._J = np.asarray(vehicle.inertia_kgm2, dtype=np.float64)
        self._Jinv: F64 = np.linalg.inv(self._J).astype(np.float64)
        self._cop = np.asarray(cfg.aero.cop_offset_m, dtype=np.float64)
        self.state = np.stack([initial_state(f.scenario) for f in flights])
        self.hover = np.array([vehicle.hover_thrust_n, 0.0, 0.0, 0.0])
        self.gravity_m_s2 = vehicle.gravity_m_s2
        self._wind_w = np.zeros((B, 3))
        self._wind_on = np.zeros((B, 2))
        for b, f in enumerate(flights):
            prof = f.scenario.wind.profile()
            self._wind_on[b] = prof.window_s(duration_s)
            self._wind_w[b] = prof.velocity_w(f.scenario.initial_euler_rad[2])
        self._rngs = [np.random.default_rng(_seed_of(f.seed, 0)) for f in flights]
        gens = [np.random.default_rng(_seed_of(f.seed, 1)) for f in flights]
        self.imu = ImuModel(
            cfg.imu, gens, cfg.imu_unit_seed, rate_hz=cfg.imu_rate_hz, noise_free=cfg.noise_free
        )
        self.dist = np.empty((B, n_imu, 6))
        self._chunk = round(_NOISE_CHUNK_S * cfg.physics_rate_hz)
        self._noise = np.zeros((B, self._chunk, 7))  # input (4) and attitude (3) noise
        self._imu_chunk = round(_NOISE_CHUNK_S * cfg.imu_rate_hz)
        self._imu_noise = np.zeros((B, self._imu_chunk, 6))
        self._actuators: Actuators | None = None  # no lag, no delay: the command held (ZOH)
        if vehicle.motor_time_constant_s != 0.0 or vehicle.control_delay_s != 0.0:
            self._actuators = Actuators(
                vehicle.motor_time_constant_s, vehicle.control_delay_s, cfg.physics_dt_s,
                np.tile(self.hover, (B, 1)),
            )  # fmt: skip

    @property
    def gyro_cov(self) -> F64:
        """Per-sample gyro white-noise covariance (3, 3)."""
        return self.imu.gyro_cov.numpy()

    @property
    def accel_cov(self) -> F64:
        """Per-sample accelerometer white-noise covariance (3, 3)."""
        return self.imu.accel_cov.numpy()

    def running(self) -> AbstractContextManager[None]:
        """Nothing to set up."""
        return nullcontext()

    def command(self, wrench_cmd: F64) -> F64:
        """The wrench saturated to what the rotors can deliver (:class:`Mixer`)."""
        return self._mixer.saturate(torch.from_numpy(np.ascontiguousarray(wrench_cmd))).numpy()

    def advance(self, k: int, u: F64, alive: npt.NDArray[np.bool_]) -> tuple[F64, F64, F64]:
        """One period of the rigid body with input and attitude noise; IMU = truth + errors."""
        cfg, B = self.cfg, len(self.state)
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
        rec_s = np.empty((B, n_rec, STATE_SIZE))
        rec_f = np.empty((B, n_rec, 3))
        rec_d = np.empty((B, n_rec, 6))
        v = self.vehicle
        u_noise = np.ascontiguousarray(self._noise[:, off : off + self._spc, 0:4])
        if self._actuators is not None:  # per-step wrench: held at 0, delivered in the noise
            u_noise = self._actuators.span(u, self._spc) + u_noise
            u = np.zeros_like(u)
        step_span(
            self.state, u, step0, self._spc, cfg.physics_dt_s, v.mass_kg, self._J, self._Jinv,
            v.gravity_m_s2, cfg.aero.drag_gain_kg_m, self._cop, self._wind_w, self._wind_on,
            cfg.aero.still_air_drag, u_noise,
            np.ascontiguousarray(self._noise[:, off : off + self._spc, 4:7]), alive,
            cfg.steps_per_imu, rec_s, rec_f, rec_d,
        )  # fmt: skip
        err = self._imu_noise[:, ioff : ioff + n_rec]
        self.dist[:, i0:i1] = rec_d
        return rec_s, rec_s[:, :, 10:13] + err[..., 0:3], rec_f + err[..., 3:6]

    def disturbance(self, n_imu: int, lost: npt.NDArray[np.bool_]) -> F64:
        """The wind force and torque recorded so far."""
        return self.dist[:, :n_imu].copy()


class Simulator(ClosedLoop):
    """B flights of our simulator stepped together, one control period per :meth:`step`.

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
        super().__init__(flights, rigid_body_plant(vehicle, cfg), cfg, estimator)
        self.vehicle = vehicle


def rigid_body_plant(vehicle: VehicleParams, cfg: SimConfig) -> PlantFactory:
    """The :class:`RigidBodyPlant` factory of ``vehicle`` under ``cfg``."""
    return lambda flights, duration_s: RigidBodyPlant(flights, duration_s, vehicle, cfg)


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
    cfg = config or SimConfig()
    return fly_plant(flights, rigid_body_plant(vehicle, cfg), controller, cfg, estimator, progress)


__all__ = [
    "Controller",
    "Estimator",
    "EstimatorFactory",
    "FlightSpec",
    "RigidBodyPlant",
    "SimConfig",
    "SimResult",
    "Simulator",
    "fly",
    "initial_state",
    "rigid_body_plant",
]
