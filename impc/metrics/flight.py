"""Metrics of a simulated flight straight from a :class:`~impc.sim.simulator.SimResult`."""

from __future__ import annotations

import numpy as np
import torch

from impc.dynamics.rotation import euler_to_quat, quat_to_euler
from impc.metrics.attitude import AttitudeMetrics, attitude_metrics
from impc.sim.simulator import SimResult


def flight_metrics(sim: SimResult, i: int) -> AttitudeMetrics:
    """Metrics of flight ``i`` of a simulation (desired attitude: level, yaw 0)."""
    t_s = sim.t_gt_ns / 1e9
    q_true = sim.gt_state[i, :, 6:10]
    euler = quat_to_euler(torch.from_numpy(q_true)).numpy()
    per_ctrl = len(sim.t_gt_ns[:-1]) // max(1, len(sim.t_ctrl_ns))
    q_at_ctrl = q_true[::per_ctrl][: len(sim.t_ctrl_ns)]
    q_est = euler_to_quat(torch.from_numpy(sim.estimate[i, :, 3:6])).numpy()
    return attitude_metrics(t_s, euler, np.zeros(3), q_est, q_at_ctrl, bool(sim.lost[i]))


__all__ = ["flight_metrics"]
