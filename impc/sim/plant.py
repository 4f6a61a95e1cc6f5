"""What one closed-loop flight batch is made of: a :class:`Plant` under a :class:`Controller`
fed by an :class:`Estimator`, recorded as a :class:`SimResult`.

A plant is the simulated vehicle side of the loop — B vehicles' physics and IMUs: it takes
the wrench of one control period, steps its truth over that period and returns the IMU
samples it took. Our simulator (:class:`~impc.sim.simulator.RigidBodyPlant`) and RotorPy
(:class:`~impc.rotorpy.plant.RotorPyPlant`) are the two; :mod:`impc.sim.loop` flies either
(batch check, logs, lost-control test, result).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
from torch import Tensor

from impc.arrays import F64, Mask
from impc.sim.config import FlightSpec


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


@runtime_checkable
class Plant(Protocol):
    """B simulated vehicles and their IMUs, stepped one control period at a time.

    The two plants differ, on purpose, only where this protocol says so: what a command
    becomes (:meth:`command`), what a lost flight is held at (:attr:`hover`), the physics and
    IMU of :meth:`advance`, the gravity the default strapdown integrator assumes
    (:attr:`gravity_m_s2`), the threads it runs under (:meth:`running`) and which estimate
    the log keeps (:attr:`logs_seen_estimate`).
    """

    @property
    def state(self) -> F64:
        """(B, 13) true state now, [r_W, v_W, q_wxyz, ω_B] (the lost-control test reads it)."""

    @property
    def hover(self) -> F64:
        """(4,) the wrench a lost flight is commanded (it is frozen anyway)."""

    @property
    def gravity_m_s2(self) -> float:
        """Gravity of the default onboard estimator (the classic strapdown integrator)."""

    @property
    def logs_seen_estimate(self) -> bool:
        """True: the estimate log holds what the controller saw (lost flights: 0); False: the
        estimator's output."""

    @property
    def gyro_cov(self) -> F64:
        """(3, 3) per-sample gyro white-noise covariance of the IMU model."""

    @property
    def accel_cov(self) -> F64:
        """(3, 3) per-sample accelerometer white-noise covariance of the IMU model."""

    def running(self) -> AbstractContextManager[None]:
        """The context a whole flight runs in (set up before the first period)."""

    def command(self, wrench_cmd: F64) -> F64:
        """What the vehicles are given for a finite command (B, 4) (a new array)."""

    def advance(self, k: int, u: F64, alive: Mask) -> tuple[F64, F64, F64]:
        """Hold ``u`` (B, 4) over control period ``k`` (flights not ``alive`` frozen).

        Returns the truth (B, n, 13), gyro (B, n, 3) and accelerometer (B, n, 3) samples at
        the n IMU instants of the period (the truth's last is :attr:`state`).
        """

    def disturbance(self, n_imu: int, lost: Mask) -> F64:
        """(B, n_imu, 6) wind force (W) and torque (B) of the first ``n_imu`` IMU samples."""


PlantFactory = Callable[[Sequence[FlightSpec], float], Plant]
"""Builds the plant of a checked batch of flights and their common duration, s."""


def batch_duration(flights: Sequence[FlightSpec]) -> float:
    """The one duration of a non-empty batch of flights, s (ValueError otherwise)."""
    if not flights:
        raise ValueError("flights: nothing to fly")
    durations = {f.scenario.duration_s for f in flights}
    if len(durations) != 1:
        raise ValueError(f"flights: a batch must share one duration, got {sorted(durations)}")
    return durations.pop()


__all__ = [
    "Controller",
    "Estimator",
    "EstimatorFactory",
    "Plant",
    "PlantFactory",
    "SimResult",
    "batch_duration",
]
