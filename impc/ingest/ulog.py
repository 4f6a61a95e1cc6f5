"""PX4 ULog adapter (pyulog): sensor_combined, attitude, ground truth and setpoints -> ENU/FLU.

Mapping (each primary message fills one FlightLog field; its companions are fixed):

- ``sensor_combined`` -> ``imu``. Gyro time is ``timestamp``; accel time is ``timestamp +
  accelerometer_timestamp_relative``. Both go on one stream at the gyro times: accel is
  linearly interpolated onto them (exact copy when every relative offset is 0, as in all
  PX4 ≥ 1.8 logs seen here); the largest offset is recorded in the metadata.
- ``vehicle_attitude`` -> ``estimate``: quaternion at ``timestamp_sample`` (or
  ``timestamp``), angular rate from ``vehicle_angular_velocity`` (or the message's own
  ``rollspeed``/``pitchspeed``/``yawspeed`` in older logs), position and velocity from
  ``vehicle_local_position``; companions are linearly interpolated onto the attitude times
  and the series is trimmed to their common time span (no extrapolation). A companion the
  log lacks leaves zeros, listed under ``missing_fields`` in the metadata.
- ``vehicle_attitude_groundtruth`` -> ``ground_truth``, with ``*_groundtruth`` companions.
- ``vehicle_thrust_setpoint`` (+ ``vehicle_torque_setpoint``) or, in older logs,
  ``actuator_controls_0`` -> ``control``. PX4 setpoints are normalised to [-1, 1]; the
  metadata says that the thrust (N) and torque (N·m) scales are unknown.
- ``vehicle_status`` (armed state, flight mode), ``vehicle_land_detected`` (in air),
  ``actuator_motors`` and ``battery_status`` feed segment selection and metadata.

Only instance 0 of each message is read. Times are PX4 boot time in ns (µs × 1000).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pyulog import ULog

from impc.arrays import F64, I64
from impc.errors import LogError
from impc.ingest.frames import quat_ned_frd_to_enu_flu, vec_frd_to_flu, vec_ned_to_enu
from impc.ingest.record import Series, SourceRecord, StepFlag, check_finite
from impc.ingest.ulog_scan import HEADER_MAGIC, scan_ulog, summarise
from impc.io.flight import ImuSeries, StateSeries, WrenchSeries

#: Primary ULog message -> FlightLog field, the map a PX4 user expects by default.
DEFAULT_ULOG_MAP: dict[str, str] = {
    "sensor_combined": "imu",
    "vehicle_attitude": "estimate",
    "vehicle_attitude_groundtruth": "ground_truth",
    "vehicle_thrust_setpoint": "control",
    "actuator_controls_0": "control",
}
#: Which field each primary may fill (the adapter knows how to build only these).
ULOG_PRIMARY_KINDS: dict[str, tuple[str, ...]] = {
    "sensor_combined": ("imu",),
    "vehicle_attitude": ("estimate", "ground_truth"),
    "vehicle_attitude_groundtruth": ("estimate", "ground_truth"),
    "vehicle_thrust_setpoint": ("control",),
    "actuator_controls_0": ("control",),
}
_COMPANIONS: dict[str, tuple[str, str]] = {  # attitude topic -> (angular rate, local position)
    "vehicle_attitude": ("vehicle_angular_velocity", "vehicle_local_position"),
    "vehicle_attitude_groundtruth": (
        "vehicle_angular_velocity_groundtruth",
        "vehicle_local_position_groundtruth",
    ),
}
_CONTEXT = ("vehicle_status", "vehicle_land_detected", "actuator_motors", "battery_status")
_BATTERY_FIELDS = ("voltage_v", "current_a", "discharged_mah", "remaining")
_REL_INVALID = 2147483647  # PX4 RELATIVE_TIMESTAMP_INVALID
_ARMED = 2  # vehicle_status.arming_state ARMED, old and new PX4
T = TypeVar("T")


def _us_to_ns(t_us: Any) -> I64:
    return np.asarray(t_us, dtype=np.int64) * 1000


def _vec(data: dict[str, Any], name: str, n: int = 3) -> F64:
    """Stack ``name[0] .. name[n-1]`` columns: -> (m, n) float64."""
    return np.stack([np.asarray(data[f"{name}[{i}]"], dtype=np.float64) for i in range(n)], -1)


def _cols(data: dict[str, Any], names: tuple[str, ...]) -> F64:
    return np.stack([np.asarray(data[k], dtype=np.float64) for k in names], -1)


def _interp(t_ns: I64, src_t_ns: I64, values: F64) -> F64:
    """Linear interpolation of ``values`` (m, k) at ``src_t_ns`` (m,) onto ``t_ns`` (n,)."""
    order = np.argsort(src_t_ns, kind="stable")
    st, keep = np.unique(src_t_ns[order], return_index=True)
    v = values[order][keep]
    x = t_ns.astype(np.float64)
    return np.stack([np.interp(x, st.astype(np.float64), v[:, j]) for j in range(v.shape[1])], -1)


def load_ulog(
    path: Path, wanted: list[str] | None, strict: bool = False
) -> tuple[ULog, dict[str, dict[str, Any]], list[dict[str, Any]]]:
    """Pre-scan ``path`` (:mod:`impc.ingest.ulog_scan`), then parse what is sound with pyulog.

    Args:
        path: The ``.ulg`` file.
        wanted: ULog message names to load (instance 0); None: every message.
        strict: Refuse a damaged file instead of dropping its damaged messages.

    Returns:
        The ULog object, message name -> field name -> numpy column, and the dropped pieces
        (:func:`~impc.ingest.ulog_scan.summarise`; empty for a sound file).

    Raises:
        LogError: Not a ULog; damaged and ``strict``; or pyulog fails on the sound part.
    """
    raw = path.read_bytes()
    if len(raw) < 16 or not raw.startswith(HEADER_MAGIC):
        raise LogError("not a ULog (bad file header)", path)
    scan = scan_ulog(raw)
    damage = summarise(scan)
    if damage and strict:
        if [d["kind"] for d in damage] == ["truncated_tail"]:
            raise LogError("truncated ULog: the last message is cut off", path)
        first = damage[0]
        raise LogError(
            f"damaged ULog (strict): {len(scan.damage)} damaged pieces, "
            f"{sum(d['bytes'] for d in damage)} bytes; first: {first['kind']} "
            f"at byte {first['first_offset']}",
            path,
        )
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its warnings
            ulog = ULog(io.BytesIO(scan.clean(raw)), wanted)
    except Exception as exc:  # third-party parser over untrusted bytes
        raise LogError(f"not a readable ULog ({type(exc).__name__}: {exc})", path) from None
    if ulog.file_corruption:  # the pre-scan should have removed every such message
        raise LogError("corrupt ULog: pyulog detected damaged messages", path)
    msgs = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    return ulog, msgs, damage


def _imu(
    msgs: dict[str, dict[str, Any]], topic: str, path: Path, notes: dict[str, Any]
) -> tuple[ImuSeries, list[str]]:
    d = msgs[topic]
    t = _us_to_ns(d["timestamp"])
    gyro = _vec(d, "gyro_rad")
    accel = _vec(d, "accelerometer_m_s2")
    check_finite(gyro, "sensor_combined.gyro_rad", path)
    check_finite(accel, "sensor_combined.accelerometer_m_s2", path)
    rel = np.asarray(d["accelerometer_timestamp_relative"], dtype=np.int64)
    valid = rel != _REL_INVALID
    if not valid.any():
        raise LogError("sensor_combined has no valid accelerometer timestamps", path)
    if np.all(rel == 0):
        how = "accel and gyro share timestamps (all offsets 0): copied"
    else:
        accel = _interp(t, t[valid] + rel[valid] * 1000, accel[valid])
        how = "accel linearly interpolated onto gyro timestamps"
    notes["imu_time_alignment"] = how
    notes["imu_accel_offset_max_us"] = int(np.abs(rel[valid]).max())
    imu = ImuSeries(t_ns=t, gyro_rad_s=vec_frd_to_flu(gyro), accel_m_s2=vec_frd_to_flu(accel))
    return imu, [topic]


def _state(
    msgs: dict[str, dict[str, Any]], topic: str, path: Path, notes: dict[str, Any]
) -> tuple[StateSeries, list[str]]:
    d = msgs[topic]
    t = _us_to_ns(d["timestamp_sample"] if "timestamp_sample" in d else d["timestamp"])
    q = _vec(d, "q", 4)
    check_finite(q, f"{topic}.q", path)
    used = [topic]
    rate_topic, pos_topic = _COMPANIONS.get(topic, ("", ""))
    lo, hi = int(t.min()), int(t.max())
    parts: dict[str, tuple[I64, F64]] = {}
    if rate_topic in msgs:
        r = msgs[rate_topic]
        rt = _us_to_ns(r["timestamp_sample"] if "timestamp_sample" in r else r["timestamp"])
        parts["omega"] = (rt, _vec(r, "xyz"))
        used.append(rate_topic)
    elif "rollspeed" in d:
        parts["omega"] = (t, _cols(d, ("rollspeed", "pitchspeed", "yawspeed")))
    if pos_topic in msgs:
        p = msgs[pos_topic]
        pt = _us_to_ns(p["timestamp_sample"] if "timestamp_sample" in p else p["timestamp"])
        parts["pos"] = (pt, _cols(p, ("x", "y", "z")))
        parts["vel"] = (pt, _cols(p, ("vx", "vy", "vz")))
        used.append(pos_topic)
    for key, (pt, pv) in parts.items():
        check_finite(pv, f"{topic} companion {key}", path)
        lo, hi = max(lo, int(pt.min())), min(hi, int(pt.max()))
    keep = (t >= lo) & (t <= hi)
    if not keep.any():
        raise LogError(f"{topic} and its companions {used[1:]} do not overlap in time", path)
    t, q = t[keep], q[keep]
    zero3 = np.zeros((len(t), 3))  # the writer takes finite values only; notes say why 0
    missing = [k for k in ("omega", "pos") if k not in parts]
    if missing:
        names = {"omega": "omega_rad_s", "pos": "position_m, velocity_m_s"}
        notes.setdefault("missing_fields", {})[topic] = [names[k] for k in missing]

    def get(key: str) -> F64:
        return _interp(t, *parts[key]) if key in parts else zero3

    series = StateSeries(
        t_ns=t,
        position_m=vec_ned_to_enu(get("pos")),
        quat_wxyz=quat_ned_frd_to_enu_flu(q),
        velocity_m_s=vec_ned_to_enu(get("vel")),
        omega_rad_s=vec_frd_to_flu(get("omega")),
    )
    return series, used


def _control(
    msgs: dict[str, dict[str, Any]], topic: str, path: Path, notes: dict[str, Any]
) -> tuple[WrenchSeries, list[str]]:
    d = msgs[topic]
    t = _us_to_ns(d["timestamp"])
    if topic == "actuator_controls_0":
        c = _vec(d, "control", 4)
        check_finite(c, f"{topic}.control", path)
        torque, force = c[:, :3], np.zeros((len(t), 3))
        force[:, 2] = -c[:, 3]  # thrust [0, 1] along -z FRD, so +z FLU below
        used = [topic]
    else:
        force = _vec(d, "xyz")
        check_finite(force, f"{topic}.xyz", path)
        if "vehicle_torque_setpoint" not in msgs:
            raise LogError(f"{topic} present but vehicle_torque_setpoint missing", path)
        tq = msgs["vehicle_torque_setpoint"]
        torque = _vec(tq, "xyz")
        check_finite(torque, "vehicle_torque_setpoint.xyz", path)
        torque = _interp(t, _us_to_ns(tq["timestamp"]), torque)
        used = [topic, "vehicle_torque_setpoint"]
    notes["control_units"] = "normalised [-1, 1] (PX4 setpoints), not N and N·m"
    notes["control_thrust_scale_n"] = "unknown"
    notes["control_torque_scale_nm"] = "unknown"
    return WrenchSeries(
        t_ns=t, force_n=vec_frd_to_flu(force), torque_nm=vec_frd_to_flu(torque)
    ), used


def _context(msgs: dict[str, dict[str, Any]], topic: str, rec: SourceRecord) -> bool:
    """Add the flag or auxiliary series of context message ``topic`` to ``rec``."""
    d = msgs[topic]
    t = _us_to_ns(d["timestamp"])
    if topic == "vehicle_status":
        armed = np.asarray(d["arming_state"]) == _ARMED
        nav = _cols(d, ("nav_state",))[:, 0]
        rec.flags["armed"] = StepFlag(t, armed)
        rec.aux["vehicle_status"] = (t, {"nav_state": nav})
    elif topic == "vehicle_land_detected":
        rec.flags["in_air"] = StepFlag(t, np.asarray(d["landed"]) == 0)
    elif topic == "actuator_motors":
        cols = {k: np.asarray(v, dtype=np.float64) for k, v in d.items() if "control[" in k}
        used = {k: v for k, v in cols.items() if np.isfinite(v).any()}  # NaN = motor unused
        rec.aux["actuator_motors"] = (t, used)
    else:
        fields = {k: np.asarray(d[k], dtype=np.float64) for k in _BATTERY_FIELDS}
        rec.aux["battery_status"] = (t, fields)
    return True


def _guarded(
    build: Callable[[], T], topic: str, rec: SourceRecord, path: Path, strict: bool, need: bool
) -> T | None:
    """``build()``, or None when message ``topic``'s fields are unusable (missing, or of the
    wrong type: a damaged format definition). That refuses the log if the message is
    needed (``need``: the IMU) or ``strict``; otherwise the drop goes to ``rec.damage``."""
    try:
        return build()
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        why = f"fields missing or of the wrong type ({type(exc).__name__}: {exc})"
        if need or strict:
            raise LogError(f"ULog message {topic}: {why}", path) from None
        rec.damage.append({"kind": "message_unusable", "message": topic, "reason": why})
        return None


def read_ulog(
    path: Path, topic_fields: dict[str, str] | None, strict: bool = False
) -> SourceRecord:
    """Read a PX4 ULog into a :class:`SourceRecord` in ENU/FLU.

    Args:
        path: The ``.ulg`` file.
        topic_fields: Primary ULog message -> FlightLog field. ``None`` uses
            :data:`DEFAULT_ULOG_MAP` and skips what the log lacks; an explicit map requires
            every listed message to be present.
        strict: Refuse a damaged log; otherwise damaged messages (and messages whose
            fields are unusable, the IMU excepted) are dropped and listed in
            ``rec.damage``.

    Returns:
        The record; ``series["imu"]`` is always present.

    Raises:
        LogError: Unreadable file, damaged and ``strict``, a listed message missing, no IMU,
            non-finite samples.
    """
    explicit = topic_fields is not None
    fmap = dict(DEFAULT_ULOG_MAP if topic_fields is None else topic_fields)
    wanted = sorted({*fmap, *(c for p in fmap for c in _COMPANIONS.get(p, ()))})
    wanted += ["vehicle_torque_setpoint", *_CONTEXT]
    ulog, msgs, damage = load_ulog(path, wanted, strict)
    if explicit and (absent := sorted(set(fmap) - set(msgs))):
        raise LogError(f"topic map names ULog messages not in the log: {absent}", path)
    fmap = {k: v for k, v in fmap.items() if k in msgs}
    if fmap.get("vehicle_thrust_setpoint") == fmap.get("actuator_controls_0") == "control":
        fmap.pop("actuator_controls_0")  # the newer message wins over the old one
    if "imu" not in fmap.values():
        raise LogError("no IMU data: message sensor_combined is missing", path)
    notes: dict[str, Any] = {"frames": "PX4 NED/FRD converted to ENU/FLU at ingest"}
    rec = SourceRecord(series={}, source_topics={}, notes=notes, damage=damage)
    for topic, fld in fmap.items():
        if fld in rec.series:
            raise LogError(
                f"two ULog messages map to {fld}: {rec.source_topics[fld]}, {topic}", path
            )
        builder: Callable[..., tuple[Series, list[str]]]
        builder = {"imu": _imu, "control": _control}.get(fld, _state)
        build: Callable[[], tuple[Series, list[str]]] = partial(builder, msgs, topic, path, notes)
        got = _guarded(build, topic, rec, path, strict, need=fld == "imu")
        if got is not None:
            rec.series[fld], rec.source_topics[fld] = got
    for topic in _CONTEXT:
        if topic in msgs:
            _guarded(partial(_context, msgs, topic, rec), topic, rec, path, strict, False)
    rec.logger_dropouts = [
        {"at_ns": int(d.timestamp) * 1000, "duration_s": float(d.duration) / 1000.0}
        for d in ulog.dropouts
    ]
    return rec


__all__ = ["DEFAULT_ULOG_MAP", "ULOG_PRIMARY_KINDS", "load_ulog", "read_ulog"]
