"""Settling of a log's own controller after steps of its attitude setpoint (issue 15).

On arrays (the ULog reader of :mod:`impc.reallog.px4_tracking` calls it): sample times
``t_us``, the estimate ``q`` and the setpoint held at those times ``q_d`` (w, x, y, z).

*Step*: the setpoint's rotation changes by at least ``step_min_deg`` within ``rise_s``,
then holds: for ``hold_s`` after the end of the rise it stays within ``hold_band_deg`` of
its post-step value, with no gap in the samples over ``max_gap_s`` (the reader passes
only in-air samples, so a landing breaks a hold). *Settling*: the project's own ST
(:func:`impc.metrics.attitude.settling_time_s`, the same function as the simulated rows:
every Euler axis of ``Θ − Θ_d`` within ±1.5° of its steady value, the mean over the last
0.5 s), on the error to the post-step setpoint from the step's start to the hold's end.
A step whose error is outside the band at the hold's end is "not settled" (None), kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from impc.arrays import F64
from impc.metrics.attitude import attitude_error_deg, settling_time_s


@dataclass(frozen=True)
class SetpointStep:
    """One setpoint step: its start ``t_s`` (the caller's time origin), its size (deg) and
    the settling time after it (s from ``t_s``; None: not settled within the hold)."""

    t_s: float
    size_deg: float
    settling_s: float | None


def _rotations(q_wxyz: F64) -> Rotation:
    return Rotation.from_quat(np.asarray(q_wxyz, dtype=np.float64), scalar_first=True)


def _euler_rad(r: Rotation) -> F64:
    """Roll, pitch, yaw (n, 3) of 3-2-1 Euler angles, as the simulated metrics use."""
    out: F64 = r.as_euler("ZYX")[:, ::-1]
    return out


def setpoint_steps(
    t_us: npt.NDArray[np.int64],
    q: F64,
    q_d: F64,
    step_min_deg: float = 5.0,
    rise_s: float = 0.1,
    hold_s: float = 1.0,
    hold_band_deg: float = 1.0,
    max_gap_s: float = 0.2,
) -> list[SetpointStep]:
    """The steps of the held setpoint ``q_d`` and the settling of ``q`` after each.

    Args:
        t_us: (n,) increasing sample times, µs (``t_s`` of a step is ``t_us * 1e-6``).
        q: (n, 4) estimated attitude (w, x, y, z) at those times.
        q_d: (n, 4) the setpoint held at those times (w, x, y, z).
        step_min_deg: least change of the setpoint's rotation within ``rise_s``, deg.
        rise_s: the rise window, s.
        hold_s: how long the post-step setpoint must hold, s.
        hold_band_deg: how far from the post-step setpoint it may move while holding, deg.
        max_gap_s: the largest gap between samples inside a step, s.
    """
    t_s = np.asarray(t_us, dtype=np.float64) * 1e-6
    r, r_d = _rotations(q), _rotations(q_d)
    n = len(t_s)
    before = np.searchsorted(t_s, t_s - rise_s, side="right") - 1  # last sample ≥ rise_s ago
    change_deg = np.zeros(n)
    ok = before >= 0
    if ok.any():
        change_deg[ok] = np.degrees((r_d[before[ok]].inv() * r_d[ok]).magnitude())
    candidates = np.flatnonzero(change_deg >= step_min_deg)
    steps: list[SetpointStep] = []
    done_until = 0
    for i in (int(c) for c in candidates):
        if i < done_until:
            continue
        j = int(before[i])
        moved = np.degrees((r_d[j].inv() * r_d[j + 1 : i + 1]).magnitude()) > hold_band_deg
        start = j + 1 + int(np.argmax(moved))  # the first sample where the setpoint moved
        rise_end = int(np.searchsorted(t_s, t_s[start] + rise_s, side="right")) - 1
        hold_end = int(np.searchsorted(t_s, t_s[rise_end] + hold_s, side="right"))
        win = slice(start, hold_end)
        ref = r_d[rise_end]
        size_deg = float(np.degrees((r_d[j].inv() * ref).magnitude()))
        held = (
            t_s[hold_end - 1] >= t_s[rise_end] + hold_s - max_gap_s
            and np.diff(t_s[win]).max(initial=0.0) <= max_gap_s
            and np.degrees((ref.inv() * r_d[rise_end:hold_end]).magnitude()).max() <= hold_band_deg
        )
        if not held or size_deg < step_min_deg:
            continue
        desired = _euler_rad(r_d[rise_end : rise_end + 1])[0]
        error = attitude_error_deg(_euler_rad(r[win]), desired)
        st = settling_time_s(t_s[win] - t_s[start], error)
        steps.append(SetpointStep(float(t_s[start]), size_deg, st if np.isfinite(st) else None))
        done_until = hold_end
    return steps


__all__ = ["SetpointStep", "setpoint_steps"]
