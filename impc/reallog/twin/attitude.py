r"""Attitude replay: a replayed body rate integrated from the logged attitude.

From the logged attitude ``q(t_a)`` at a window's start, the replayed body rate
``ω̂(t_k)`` (:func:`.replay.replay_rates`) is integrated per IMU interval with the mean of its
two ends, ``q_{k+1} = q_k ⊗ exp(½ (ω̂_k + ω̂_{k+1}) Δt_k)`` (body frame, the
:mod:`impc.dynamics.rotation` helpers, float64), and compared with the logged attitude at the
window's end: the angle of ``q̂⁻¹ ⊗ q``, degrees. The logged attitude is the flight's ground
truth where it has one, else its estimate (PX4 ``vehicle_attitude``), interpolated to the IMU
times by spherical linear interpolation (:class:`scipy.spatial.transform.Slerp`).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation, Slerp

from impc.arrays import F64
from impc.dynamics.rotation import quat_multiply, rotvec_to_quat
from impc.io.flight import FlightLog
from impc.metrics.attitude import rotation_angle_rad


def logged_attitude(flight: FlightLog) -> tuple[F64, F64, str] | None:
    """(times in s from the first IMU sample, (n, 4) quaternions w x y z, which series), or
    None where the flight has neither ground truth nor estimate."""
    for name, series in (("ground_truth", flight.ground_truth), ("estimate", flight.estimate)):
        if series is not None and len(series.t_ns) >= 2:
            t: F64 = ((series.t_ns - int(flight.imu.t_ns[0])) * 1e-9).astype(np.float64)
            return t, np.asarray(series.quat_wxyz, dtype=np.float64), name
    return None


def attitude_at(t_att_s: F64, q_wxyz: F64, t_s: F64) -> F64:
    """(n, 4) logged attitude at ``t_s`` (inside ``t_att_s``'s span), slerp, w x y z."""
    keep = np.concatenate(([True], np.diff(t_att_s) > 0))
    rot = Rotation.from_quat(q_wxyz[keep][:, [1, 2, 3, 0]])
    xyzw = Slerp(t_att_s[keep], rot)(t_s).as_quat()
    out: F64 = xyzw[:, [3, 0, 1, 2]]
    return out


def integrate_body_rate(q0_wxyz: F64, omega_rad_s: F64, t_s: F64) -> F64:
    """(w, 4) attitude at the last sample: ``q0`` (w, 4) advanced by the body rate
    ``omega_rad_s`` (w, s, 3) sampled at ``t_s`` (w, s), mean rate per interval."""
    q = torch.as_tensor(q0_wxyz, dtype=torch.float64)
    w = torch.as_tensor(omega_rad_s, dtype=torch.float64)
    dt = torch.as_tensor(np.diff(t_s, axis=1), dtype=torch.float64)
    steps = rotvec_to_quat(0.5 * (w[:, 1:] + w[:, :-1]) * dt[..., None])
    for k in range(steps.shape[1]):
        q = quat_multiply(q, steps[:, k])
        q = q / q.norm(dim=-1, keepdim=True)
    out: F64 = q.numpy()
    return out


def angle_error_deg(q_pred_wxyz: F64, q_true_wxyz: F64) -> F64:
    """(w,) rotation angle between two attitudes (w, 4), degrees."""
    out: F64 = np.degrees(rotation_angle_rad(q_pred_wxyz, q_true_wxyz))
    return out


__all__ = ["angle_error_deg", "attitude_at", "integrate_body_rate", "logged_attitude"]
