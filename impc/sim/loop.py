"""The one closed loop: any :class:`~impc.sim.plant.Plant` flown at the control rate.

Per control period the controller sees the onboard estimate (lost flights: 0), returns a
wrench ``[T, τ]``; the plant turns it into what the vehicles get (a lost flight: hover),
steps its truth over the period and samples its IMU, which feeds the estimator. A flight
whose tilt exceeds ``lost_tilt_deg`` or that reaches the ground is marked lost and frozen
from then on (its log ends there).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

from impc.arrays import F64
from impc.dynamics.rotation import quat_to_matrix
from impc.estimation.strapdown_fast import FastStrapdown
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.plant import Controller, EstimatorFactory, PlantFactory, SimResult, batch_duration


class ClosedLoop:
    """B flights of one plant stepped together, one control period per :meth:`step`.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        plant: builds the plant of the checked batch.
        config: rates and the lost-control tilt (and the plant's own settings).
        estimator: builds the onboard estimator (default: the classic strapdown integrator
            with the plant's ``gravity_m_s2``).
    """

    def __init__(
        self,
        flights: Sequence[FlightSpec],
        plant: PlantFactory,
        config: SimConfig | None = None,
        estimator: EstimatorFactory | None = None,
    ) -> None:
        cfg = self.cfg = config or SimConfig()
        self.duration_s = batch_duration(flights)
        self.flights = list(flights)
        self.plant = plant(self.flights, self.duration_s)
        B = self.batch_size = len(flights)
        self.n_ctrl = round(self.duration_s * cfg.control_rate_hz)
        self.k = 0
        n_imu = self.n_ctrl * cfg.imu_per_control
        s0 = self.plant.state
        R0 = quat_to_matrix(torch.from_numpy(s0[:, 6:10])).numpy()
        g = self.plant.gravity_m_s2
        make = estimator or (lambda R, v, p: FastStrapdown(R, v, p, g))
        self.estimator = make(R0, s0[:, 3:6].copy(), s0[:, 0:3].copy())
        self.gt = np.empty((B, n_imu + 1, s0.shape[1]))
        self.gt[:, 0] = s0
        self.gyro = np.empty((B, n_imu, 3))
        self.accel = np.empty((B, n_imu, 3))
        self.est_log = np.empty((B, self.n_ctrl, 12))
        self.ctrl_log = np.empty((B, self.n_ctrl, 4))
        self.alive = np.ones(B, dtype=np.bool_)
        self.lost_time_s = np.full(B, np.nan)
        self._x_est = self.estimator.state12()

    @property
    def state(self) -> F64:
        """(B, 13) true state now, [r_W, v_W, q_wxyz, ω_B]."""
        return self.plant.state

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
        plant = self.plant
        u = plant.command(wrench_cmd)
        u[~self.alive] = plant.hover
        self.est_log[:, k] = self.estimate() if plant.logs_seen_estimate else self._x_est
        self.ctrl_log[:, k] = u
        truth, gyro, accel = plant.advance(k, u, self.alive)
        n_rec = cfg.imu_per_control
        i0, i1 = k * n_rec, (k + 1) * n_rec
        self.gyro[:, i0:i1] = gyro
        self.accel[:, i0:i1] = accel
        self.estimator.update_block(self.gyro[:, i0:i1], self.accel[:, i0:i1], 1 / cfg.imu_rate_hz)
        self._x_est = self.estimator.state12()
        self.gt[:, i0 + 1 : i1 + 1] = truth
        q = plant.state[:, 6:10]
        cos_tilt = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        newly = self.alive & (
            (cos_tilt < math.cos(math.radians(cfg.lost_tilt_deg))) | (plant.state[:, 2] <= 0.0)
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
            disturbance=self.plant.disturbance(n_imu, ~self.alive),
            lost=~self.alive,
            lost_time_s=self.lost_time_s.copy(),
            gyro_cov=self.plant.gyro_cov,
            accel_cov=self.plant.accel_cov,
        )


def fly_plant(
    flights: Sequence[FlightSpec],
    plant: PlantFactory,
    controller: Controller,
    config: SimConfig | None = None,
    estimator: EstimatorFactory | None = None,
    progress: Callable[[int], None] | None = None,
) -> SimResult:
    """Fly ``flights`` together (one batch) in ``plant`` under ``controller``; record them.

    Args:
        flights: the flights; all with the same ``scenario.duration_s``.
        plant: builds the plant (our simulator's, RotorPy's) of the batch.
        controller: the controller (reset to the batch size here).
        config: simulator settings.
        estimator: builds the onboard estimator (default: classic strapdown integrator).
        progress: called with the number of control periods done, after each period.
    """
    loop = ClosedLoop(flights, plant, config, estimator)
    controller.reset(loop.batch_size)
    with loop.plant.running():
        while not loop.done:
            u = controller(loop.t_s, torch.from_numpy(loop.estimate()))
            loop.step(u.detach().to(torch.float64).numpy())
            if progress is not None:
                progress(loop.k)
    return loop.result()


__all__ = ["ClosedLoop", "fly_plant"]
