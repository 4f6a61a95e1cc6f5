"""What of a flight the twin fit may use, and the one-line errors where it is too little.

Airborne: the ingest's ``in_air_intervals_s`` where it recorded them (PX4 land detector),
else the samples whose thrust setpoint exceeds ``airborne_thrust_min`` (stated in the
report). Left out: the first ``settle_s`` (the lag's start-up), IMU intervals outside the
setpoints' span, and intervals whose held setpoint saturates a motor: the motor commands
``P v`` of PX4's normalised allocation ``P`` (:mod:`.geometry`) within
``saturation_margin`` of 0 or 1 (the delivered wrench is not the commanded one there),
now or within the last ``saturation_memory_s`` (what the delay and the lag still carry).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from impc.arrays import F64
from impc.errors import LogError
from impc.io.flight import FlightLog
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.fit import FitData


def _airborne_intervals(flight: FlightLog) -> list[list[float]] | None:
    seg = (flight.metadata.get("ingest") or {}).get("segment") or {}
    got = seg.get("in_air_intervals_s")
    return None if got is None else [list(map(float, iv)) for iv in got]


def fit_data(
    flight: FlightLog, cfg: TwinConfig, where: Path, allocation: F64
) -> tuple[FitData, dict[str, Any]]:
    """The fit's samples and a description of what was used (for the report).

    ``allocation``: (n, 4) motor command per unit setpoint (PX4's normalised ``P``).

    Raises:
        LogError: no setpoints, IMU below ``min_imu_rate_hz``, never airborne, or less than
            ``min_airborne_s`` of usable airborne data (one line naming ``where``).
    """
    if flight.control is None or len(flight.control.t_ns) < 10:
        raise LogError("no thrust/torque setpoints (/control): a twin needs them", where)
    imu, c = flight.imu, flight.control
    t0 = int(imu.t_ns[0])
    t: F64 = ((imu.t_ns - t0) * 1e-9).astype(np.float64)
    rate_hz = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    if rate_hz < cfg.min_imu_rate_hz:
        raise LogError(f"IMU at {rate_hz:.1f} Hz, below the {cfg.min_imu_rate_hz:g} Hz a twin "
                       "needs", where)  # fmt: skip
    tc: F64 = ((c.t_ns - t0) * 1e-9).astype(np.float64)
    u = np.concatenate((c.force_n[:, 2:3], c.torque_nm), -1)
    intervals = _airborne_intervals(flight)
    held = np.clip(np.searchsorted(tc, t[:-1], side="right") - 1, 0, len(tc) - 1)
    if intervals is not None:
        t_abs = t[:-1] + (t0 - int(flight.metadata["ingest"].get("t0_ns", t0))) * 1e-9
        air = np.zeros(len(t) - 1, dtype=bool)
        for lo, hi in intervals:
            air |= (t_abs >= lo) & (t_abs <= hi)
        how = "the ingest's in-air intervals (PX4 land detector)"
    else:
        air = u[held, 0] > cfg.airborne_thrust_min
        how = f"thrust setpoint > {cfg.airborne_thrust_min:g} (no land detector in the log)"
    dt = np.diff(t)
    if not air.any():
        raise LogError(f"never airborne ({how}): nothing to identify", where)
    m = cfg.saturation_margin
    motors = u @ allocation.T  # (n_ctrl, n)
    sat_c = np.concatenate(([0], np.cumsum(((motors <= m) | (motors >= 1 - m)).any(-1))))
    # an interval is saturated if a setpoint held in the last saturation_memory_s was
    first = np.clip(np.searchsorted(tc, t[:-1] - cfg.saturation_memory_s, side="right") - 1,
                    0, len(tc) - 1)  # fmt: skip
    sat = sat_c[held + 1] - sat_c[first] > 0
    inside = (t[:-1] >= tc[0] + cfg.settle_s) & (t[1:] <= tc[-1])
    use = air & inside & ~sat
    airborne_s, usable_s = float(dt[air].sum()), float(dt[use].sum())
    if usable_s < cfg.min_airborne_s:
        raise LogError(
            f"only {usable_s:.2f} s usable airborne data ({airborne_s:.2f} s airborne, "
            f"{how}), a twin needs {cfg.min_airborne_s:g} s",
            where,
        )
    rows = np.flatnonzero(use).astype(np.int64)
    ctrl_rate = 1.0 / float(np.median(np.diff(tc)))
    info: dict[str, Any] = {
        "imu_rate_hz": rate_hz,
        "setpoint_rate_hz": ctrl_rate,
        "airborne_by": how,
        "airborne_s": airborne_s,
        "usable_s": usable_s,
        "time_range_s": [float(t[rows[0]]), float(t[rows[-1] + 1])],
        "imu_intervals_used": len(rows),
        "imu_intervals_airborne": int(air.sum()),
        "motor_saturated_airborne_fraction": float(sat[air].mean()),
        "time_origin": "s from the first IMU sample of the ingested flight",
    }
    if ctrl_rate < 0.5 * rate_hz:
        info["setpoint_rate_note"] = (
            f"setpoints logged at {ctrl_rate:.1f} Hz, below the IMU's {rate_hz:.0f} Hz: the "
            "controller's commands between the logged samples are not in the log (the fit "
            "interpolates or holds them, setpoint_hold)"
        )
    data = FitData(t, imu.gyro_rad_s.astype(np.float64), imu.accel_m_s2[:, 2].astype(np.float64),
                   tc, u.astype(np.float64), rows)  # fmt: skip
    return data, info


def mean_thrust(data: FitData) -> F64:
    """Mean thrust setpoint over the used intervals (the hover-throttle estimate)."""
    held = np.clip(np.searchsorted(data.t_ctrl_s, data.t_imu_s[data.rows], side="right") - 1,
                   0, len(data.t_ctrl_s) - 1)  # fmt: skip
    out: F64 = np.asarray(data.u[held, 0].mean())
    return out


__all__ = ["fit_data", "mean_thrust"]
