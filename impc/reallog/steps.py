r"""A real log's IMU as tensors with per-sample periods, grouped into variable-length periods.

Real logs are not the simulator's fixed 200 Hz / 50 Hz grid (PX4's ``sensor_combined``
jitters between 2.5 and 9 ms, its setpoints between 10 and 28 ms), so the fixed
``imu_per_step`` windows of :mod:`impc.imperative.dataset` do not apply. Here every sample ``i``
is held over its own period ``dt_i = t_i − t_{i−1}`` (the first sample: the median), and a
period between two boundary instants ``[t_a, t_b)`` owns the samples with ``t_a ≤ t_i < t_b``
(the convention of :func:`impc.reallog.effectiveness.steps_from_arrays`, so the period means
agree with it exactly). Periods are padded to a common length at the *front* with
near-zero-duration samples, which leave :func:`~impc.estimation.preintegration.preintegrate`'s
increments unchanged (to 1e-9) and keep each period's last sample last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
from scipy.spatial.transform import Rotation, Slerp
from torch import Tensor

from impc.arrays import I64
from impc.errors import LogError
from impc.estimation.preintegration import Preintegrated, preintegrate
from impc.io.flight import FlightLog
from impc.io.schema import TOPIC_GROUND_TRUTH

# Padding slots: gyro 1 rad/s held 1 ns (a 1.7e-9 rad rotation). Not exactly zero, where
# so3_exp's unselected branch is 0/0 and its gradient NaN.
PAD_DT_S = 1e-9


@dataclass(frozen=True)
class ImuTrack:
    """One flight's raw IMU.

    Attributes:
        t_ns: (n,) sample times, ns.
        imu: (n, 6) raw [gyro rad/s, accel m/s²], float64.
        dt_s: (n,) period each sample is held over, s.
    """

    t_ns: I64
    imu: Tensor
    dt_s: Tensor

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_ns.shape[0])


@dataclass(frozen=True)
class Periods:
    """Samples grouped by period, front-padded to the longest period.

    Attributes:
        index: (S, L) sample index of each slot (padding: the period's first sample).
        valid: (S, L) whether a slot is a real sample.
        first: (S,) index of each period's first sample.
        count: (S,) samples per period (≥ 1).
    """

    index: Tensor
    valid: Tensor
    first: Tensor
    count: Tensor

    @property
    def n(self) -> int:
        """Number of periods S."""
        return int(self.first.shape[0])


def imu_track(flight: FlightLog) -> ImuTrack:
    """The IMU of ``flight`` with per-sample periods."""
    t = flight.imu.t_ns
    d = np.diff(t).astype(np.float64) * 1e-9
    first = float(np.median(d)) if len(d) else 5e-3
    imu = np.concatenate((flight.imu.gyro_rad_s, flight.imu.accel_m_s2), -1)
    return ImuTrack(t, torch.from_numpy(imu), torch.from_numpy(np.concatenate(([first], d))))


def periods_between(t_imu_ns: I64, bounds_ns: I64) -> tuple[Periods, npt.NDArray[np.bool_]]:
    """Group samples into the periods ``[bounds_k, bounds_{k+1})``.

    Returns:
        The non-empty periods and, per interval of ``bounds_ns`` (len − 1), whether it is one.
    """
    i0 = np.searchsorted(t_imu_ns, bounds_ns[:-1], side="left")
    i1 = np.searchsorted(t_imu_ns, bounds_ns[1:], side="left")
    ok = i1 > i0
    i0, cnt = i0[ok], (i1 - i0)[ok]
    L = int(cnt.max()) if len(cnt) else 1
    slot = np.arange(L)[None, :] - (L - cnt)[:, None]  # (S, L): < 0 on padding
    index = i0[:, None] + np.maximum(slot, 0)
    return Periods(
        index=torch.from_numpy(index).long(),
        valid=torch.from_numpy(slot >= 0),
        first=torch.from_numpy(i0).long(),
        count=torch.from_numpy(cnt).long(),
    ), ok


def period_means(imu: Tensor, periods: Periods) -> Tensor:
    """Mean sample (S, 6) of each period of ``imu`` (n, 6) (differentiable)."""
    # imu: (n, 6) -> (S, 6)
    w = periods.valid.to(imu.dtype).unsqueeze(-1)  # (S, L, 1)
    total: Tensor = (imu[periods.index] * w).sum(-2)
    return total / periods.count.to(imu.dtype).unsqueeze(-1)


def preintegrate_periods(imu: Tensor, dt_s: Tensor, periods: Periods) -> Preintegrated:
    """Increments of each period of ``imu`` (n, 6), samples held over ``dt_s`` (n,)."""
    # imu: (n, 6); dt_s: (n,) -> batch (S,)
    v = periods.valid.unsqueeze(-1)  # (S, L, 1)
    win = imu[periods.index]  # (S, L, 6)
    gyro = torch.where(v, win[..., :3], torch.ones((), dtype=imu.dtype))
    accel = torch.where(v, win[..., 3:], torch.zeros((), dtype=imu.dtype))
    return preintegrate(gyro, accel, padded_dt(dt_s, periods))


def padded_dt(dt_s: Tensor, periods: Periods) -> Tensor:
    """Per-slot periods (S, L): the samples' own, ``PAD_DT_S`` on padding."""
    return torch.where(
        periods.valid, dt_s[periods.index], torch.full((), PAD_DT_S, dtype=dt_s.dtype)
    )


def split_time_ns(t_ns: I64, holdout_fraction: float) -> int:
    """The instant after which the last ``holdout_fraction`` of ``t_ns``'s span is held out."""
    return int(t_ns[0] + round((1.0 - holdout_fraction) * float(t_ns[-1] - t_ns[0])))


def truth_rotations(flight: FlightLog, t_ns: I64, name: str) -> tuple[Tensor, Tensor]:
    """Ground-truth attitude slerped at ``t_ns``: (n, 3, 3) body→world, and (n,) in-range mask.

    Raises:
        LogError: the log has no ``/ground_truth`` (message names ``name``).
    """
    gt = flight.ground_truth
    if gt is None or len(gt.t_ns) < 2:
        raise LogError(f"no ground truth for the attitude RMSE ({TOPIC_GROUND_TRUTH})", name)
    rot = Rotation.from_quat(gt.quat_wxyz, scalar_first=True)
    inside = (t_ns >= gt.t_ns[0]) & (t_ns <= gt.t_ns[-1])
    tq = np.clip(t_ns, gt.t_ns[0], gt.t_ns[-1]).astype(np.float64)
    R = Slerp(gt.t_ns.astype(np.float64), rot)(tq).as_matrix()
    return torch.from_numpy(R), torch.from_numpy(inside)


__all__ = [
    "ImuTrack",
    "Periods",
    "imu_track",
    "padded_dt",
    "period_means",
    "periods_between",
    "preintegrate_periods",
    "split_time_ns",
    "truth_rotations",
]
