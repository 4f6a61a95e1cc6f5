"""One simulated flight of a :class:`~impc.sim.simulator.SimResult` as a :class:`FlightLog`.

Topics as DESIGN §3: raw IMU (200 Hz), applied control and onboard estimate (50 Hz), ground
truth (200 Hz, from t = 0), the desired pose (50 Hz: level attitude at the start position),
and the wind wrench actually applied (200 Hz, force and torque in the body frame). A flight
that lost control ends at the control step where the loss was detected.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from impc.dynamics.rotation import euler_to_quat, quat_to_matrix
from impc.io.flight import FlightLog, ImuSeries, PoseSeries, StateSeries, WrenchSeries
from impc.sim.simulator import SimResult


def _until(t_ns: np.ndarray, end_ns: int) -> slice:
    return slice(0, int(np.searchsorted(t_ns, end_ns, side="right")))


def flight_log(sim: SimResult, i: int, metadata: dict[str, Any]) -> FlightLog:
    """Flight ``i`` of ``sim`` with ``metadata`` (a YAML-able dict) attached.

    Args:
        sim: a simulated batch.
        i: the flight's index in the batch.
        metadata: flight metadata; ``lost_control`` and ``lost_time_s`` are added here.
    """
    lost = bool(sim.lost[i])
    end_ns = (
        round(float(sim.lost_time_s[i]) * 1e9) if lost else int(sim.t_gt_ns[-1])
    )  # inclusive end of the log
    gt_sl = _until(sim.t_gt_ns, end_ns)
    imu_sl = _until(sim.t_imu_ns, end_ns)
    ctrl_sl = slice(0, int(np.searchsorted(sim.t_ctrl_ns, end_ns, side="left")) or 1)
    gt = sim.gt_state[i, gt_sl]
    est = sim.estimate[i, ctrl_sl]
    u = sim.control[i, ctrl_sl]
    t_ctrl = sim.t_ctrl_ns[ctrl_sl]
    q_est = euler_to_quat(torch.from_numpy(est[:, 3:6])).numpy()
    n_ctrl = len(t_ctrl)
    # Wind force in body axes at the IMU instants (gt index k + 1 is IMU sample k).
    R = quat_to_matrix(torch.from_numpy(sim.gt_state[i, 1:, 6:10][imu_sl])).numpy()
    f_w = sim.disturbance[i, imu_sl, 0:3]
    f_b = np.einsum("nji,nj->ni", R, f_w)
    meta = dict(metadata)
    meta["lost_control"] = lost
    meta["lost_time_s"] = float(sim.lost_time_s[i]) if lost else None
    return FlightLog(
        imu=ImuSeries(
            t_ns=sim.t_imu_ns[imu_sl].copy(),
            gyro_rad_s=sim.gyro_rad_s[i, imu_sl].copy(),
            accel_m_s2=sim.accel_m_s2[i, imu_sl].copy(),
            gyro_cov=sim.gyro_cov.copy(),
            accel_cov=sim.accel_cov.copy(),
        ),
        metadata=meta,
        control=WrenchSeries(
            t_ns=t_ctrl.copy(),
            force_n=np.stack((np.zeros(n_ctrl), np.zeros(n_ctrl), u[:, 0]), -1),
            torque_nm=u[:, 1:4].copy(),
        ),
        estimate=StateSeries(
            t_ns=t_ctrl.copy(),
            position_m=est[:, 0:3].copy(),
            quat_wxyz=q_est,
            velocity_m_s=est[:, 6:9].copy(),
            omega_rad_s=est[:, 9:12].copy(),
        ),
        ground_truth=StateSeries(
            t_ns=sim.t_gt_ns[gt_sl].copy(),
            position_m=gt[:, 0:3].copy(),
            quat_wxyz=gt[:, 6:10].copy(),
            velocity_m_s=gt[:, 3:6].copy(),
            omega_rad_s=gt[:, 10:13].copy(),
        ),
        reference=PoseSeries(
            t_ns=t_ctrl.copy(),
            position_m=np.tile(sim.gt_state[i, 0, 0:3], (n_ctrl, 1)),
            quat_wxyz=np.tile([1.0, 0.0, 0.0, 0.0], (n_ctrl, 1)),
        ),
        disturbance=WrenchSeries(
            t_ns=sim.t_imu_ns[imu_sl].copy(),
            force_n=f_b,
            torque_nm=sim.disturbance[i, imu_sl, 3:6].copy(),
        ),
    )


__all__ = ["flight_log"]
