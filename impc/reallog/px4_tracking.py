"""How well the log's own controller tracked its attitude setpoint (PX4 ULog, issue 15).

The row of the twin's evaluation that no simulation gives: in the in-air part of the log
(``vehicle_land_detected.landed`` false), the angle of the rotation between PX4's estimate
``vehicle_attitude.q`` and its setpoint ``vehicle_attitude_setpoint.q_d`` (the setpoint held
from its last message, i.e. what the attitude controller was asked at that instant), and
the roll and pitch errors alone; and the settling after the setpoint's steps where the log
has them (:mod:`impc.reallog.setpoint_steps`, the project's own ST). Read with pyulog;
one-line errors name the file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from impc.arrays import F64
from impc.errors import LogError
from impc.metrics.attitude import wrap_deg
from impc.reallog.setpoint_steps import SetpointStep, setpoint_steps

_TOPICS = ("vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_land_detected")


@dataclass(frozen=True)
class AttitudeTracking:
    """The log's attitude tracking in the air.

    Attributes:
        in_air_s: time in the air the figures cover, s.
        samples: attitude samples in it.
        angle_rmse_deg: RMS rotation angle between estimate and setpoint, deg.
        roll_rmse_deg, pitch_rmse_deg: RMS roll / pitch error, deg.
        setpoint_rate_hz: messages of vehicle_attitude_setpoint per second in the air.
        steps_found, steps_settled: setpoint steps in the air, and those that settled.
        settling_median_s, settling_max_s: over the settled steps, s (None: none settled).
        steps: each step (``t_s`` from the log's start, ``size_deg``, ``settling_s`` or
            None: not settled within its hold).
        steps_note: what the step search found, in words (e.g. that the log has none).
    """

    in_air_s: float
    samples: int
    angle_rmse_deg: float
    roll_rmse_deg: float
    pitch_rmse_deg: float
    setpoint_rate_hz: float
    steps_found: int
    steps_settled: int
    settling_median_s: float | None
    settling_max_s: float | None
    steps: tuple[SetpointStep, ...]
    steps_note: str

    def to_json(self) -> dict[str, Any]:
        """JSON-safe fields."""
        out = asdict(self)
        out["steps"] = [asdict(s) for s in self.steps]
        return out


def _step_summary(steps: list[SetpointStep], step_min_deg: float) -> dict[str, Any]:
    """The step fields of :class:`AttitudeTracking`."""
    settled = [s.settling_s for s in steps if s.settling_s is not None]
    if not steps:
        note = (f"no setpoint step of at least {step_min_deg:g}° within 0.1 s followed by a "
                "1 s hold in the air: the log has none")  # fmt: skip
    else:
        note = (
            f"{len(steps)} setpoint step(s) of at least {step_min_deg:g}°, {len(settled)} settled"
        )
    return {
        "steps_found": len(steps),
        "steps_settled": len(settled),
        "settling_median_s": float(np.median(settled)) if settled else None,
        "settling_max_s": float(np.max(settled)) if settled else None,
        "steps": tuple(steps),
        "steps_note": note,
    }


def _quats(d: dict[str, npt.NDArray[Any]], name: str) -> F64:
    return np.stack([d[f"{name}[{i}]"] for i in range(4)], axis=-1).astype(np.float64)


def _roll_pitch(q: F64) -> tuple[F64, F64]:
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return roll, pitch


def _in_air(
    t_us: npt.NDArray[np.int64], land: dict[str, npt.NDArray[Any]]
) -> npt.NDArray[np.bool_]:
    """Whether each time is in the air (the last landed flag before it is false)."""
    idx = np.searchsorted(land["timestamp"], t_us, side="right") - 1
    landed = np.asarray(land["landed"], dtype=bool)
    air: npt.NDArray[np.bool_] = (idx >= 0) & ~landed[np.clip(idx, 0, None)]
    return air


def attitude_tracking(ulog_path: Path, step_min_deg: float = 5.0) -> AttitudeTracking:
    """The attitude tracking of the log at ``ulog_path`` in the air.

    ``step_min_deg``: the least setpoint step counted (:func:`setpoint_steps`).

    Raises:
        LogError: the log lacks one of the three topics, or is never in the air with a
            setpoint.
    """
    from pyulog import ULog

    try:
        log = ULog(str(ulog_path), list(_TOPICS))
    except Exception as exc:  # pyulog raises bare exceptions on damaged files
        raise LogError(f"cannot read the ULog ({type(exc).__name__})", ulog_path) from None
    data = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    missing = [t for t in _TOPICS if t not in data]
    if missing:
        msg = f"no {', '.join(missing)}: the log's attitude tracking is unknown"
        raise LogError(msg, ulog_path)
    att, sp, land = (data[t] for t in _TOPICS)
    t = att["timestamp"].astype(np.int64)
    k = np.searchsorted(sp["timestamp"], t, side="right") - 1
    use = _in_air(t, land) & (k >= 0)
    if not use.any():
        raise LogError("never in the air with an attitude setpoint", ulog_path)
    q, q_d = _quats(att, "q")[use], _quats(sp, "q_d")[k[use]]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q_d /= np.linalg.norm(q_d, axis=1, keepdims=True)
    dot = np.clip(np.abs(np.sum(q * q_d, axis=1)), 0.0, 1.0)
    angle = 2 * np.arccos(dot)
    (r, p), (r_d, p_d) = _roll_pitch(q), _roll_pitch(q_d)
    t_air = t[use]
    span_s = float(t_air[-1] - t_air[0]) * 1e-6
    in_span = (sp["timestamp"] >= t_air[0]) & (sp["timestamp"] <= t_air[-1])
    steps = setpoint_steps(t_air - int(log.start_timestamp), q, q_d, step_min_deg=step_min_deg)
    return AttitudeTracking(
        in_air_s=span_s,
        samples=int(use.sum()),
        angle_rmse_deg=float(np.degrees(np.sqrt(np.mean(angle**2)))),
        roll_rmse_deg=float(np.sqrt(np.mean(wrap_deg(np.degrees(r - r_d)) ** 2))),
        pitch_rmse_deg=float(np.sqrt(np.mean(wrap_deg(np.degrees(p - p_d)) ** 2))),
        setpoint_rate_hz=float(in_span.sum() / span_s) if span_s > 0 else 0.0,
        **_step_summary(steps, step_min_deg),
    )


__all__ = ["AttitudeTracking", "attitude_tracking"]
