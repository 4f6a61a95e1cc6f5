"""Source file -> :class:`~impc.io.flight.FlightLog`: adapter, segment, quality, metadata.

Steps for one source: check the file's kind by content, run the adapter (frames converted
there), choose the segment on the IMU time line (time window first, then the longest
armed / in-air run), cut every series to it, assess each series' timestamps in source
order, repair the order (stable sort, drop repeated times), and assemble the metadata. The
metadata holds no wall-clock time and no absolute path, so re-ingesting the same file with
the same map gives the same bytes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

import impc
from impc.arrays import F64, I64, Mask
from impc.errors import LogError
from impc.ingest.kind import check_kind
from impc.ingest.quality import assess, longest_run, repair_order, true_runs
from impc.ingest.record import SERIES_FIELDS, Series, SourceRecord, file_sha256
from impc.ingest.ros import read_ros
from impc.ingest.sources import QualityConfig, SourceConfig
from impc.ingest.ulog import read_ulog
from impc.io import schema
from impc.io.columns import in_stamp_range
from impc.io.flight import FlightLog

_TOPIC_OF = {s.field: s.topic for s in schema.TOPICS}
_FIXED = ("gyro_cov", "accel_cov")  # per-series constants, not per-sample arrays
_NAV_STATES = {  # PX4 vehicle_status.nav_state values with the same meaning in old and new PX4
    0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO_MISSION", 4: "AUTO_LOITER",
    5: "AUTO_RTL", 10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD",
    15: "STAB", 17: "AUTO_TAKEOFF", 18: "AUTO_LAND", 19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
}  # fmt: skip


def read_source(src: SourceConfig, path: Path) -> SourceRecord:
    """Check ``path``'s kind and read it with the matching adapter.

    Args:
        src: The source's configuration.
        path: Where the file is (``src.file`` resolved against the repo root).
    """
    check_kind(path, src.kind)
    if src.kind == "ulog":
        return read_ulog(path, src.topic_fields(), src.strict)
    return read_ros(path, src.topic_fields(), src.stamp, src.odom_twist_frame, src.strict)


def _cut(series: Series, idx: I64) -> Series:
    """Samples ``idx`` (m,) of every per-sample array of ``series``."""
    changes = {
        f.name: getattr(series, f.name)[idx]
        for f in dataclasses.fields(series)
        if f.name not in _FIXED
    }
    return dataclasses.replace(series, **changes)


def _r(x: float) -> float:
    return round(float(x), 6)


def _runs_s(t: I64, mask: Mask, t0: int) -> list[list[float]]:
    return [[_r((t[a] - t0) * 1e-9), _r((t[b - 1] - t0) * 1e-9)] for a, b in true_runs(mask)]


def _segment(src: SourceConfig, rec: SourceRecord, path: Path) -> tuple[int, int, dict[str, Any]]:
    """Choose ``[lo, hi]`` (ns, inclusive) on the sorted IMU times; metadata of the choice."""
    t = np.sort(rec.series["imu"].t_ns)
    t0 = int(t[0])
    mask: Mask = np.ones(len(t), dtype=bool)
    seg = src.segment
    info: dict[str, Any] = {"select": seg.select, "window_s": seg.window_s}
    if seg.window_s is not None:
        rel = (t - t0) * 1e-9
        mask &= (rel >= seg.window_s[0]) & (rel <= seg.window_s[1])
    for name, flag in sorted(rec.flags.items()):
        info[f"{name}_intervals_s"] = _runs_s(t, flag.at(t), t0)
    if seg.select != "all":
        for need in ("armed", "in_air") if seg.select == "in_air" else ("armed",):
            if need not in rec.flags:
                raise LogError(f"segment.select={seg.select} but the log has no {need} state", path)
            mask &= rec.flags[need].at(t)
    run = longest_run(mask)
    if run is None:
        raise LogError(f"no IMU samples left after segment selection {info}", path)
    lo, hi = int(t[run[0]]), int(t[run[1] - 1])
    info |= {
        "from_s": _r((lo - t0) * 1e-9),
        "to_s": _r((hi - t0) * 1e-9),
        "candidate_runs": len(true_runs(mask)),
    }
    return lo, hi, info


def _aux_summary(rec: SourceRecord, lo: int, hi: int, t0: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for topic, (t, cols) in sorted(rec.aux.items()):
        if topic == "vehicle_status":
            nav = cols["nav_state"].astype(np.int64)
            change = np.flatnonzero(np.concatenate(([True], nav[1:] != nav[:-1])))
            out["flight_modes"] = [
                {
                    "at_s": _r((t[i] - t0) * 1e-9),
                    "nav_state": int(nav[i]),
                    "name": _NAV_STATES.get(int(nav[i]), f"nav_state_{int(nav[i])}"),
                }
                for i in change
            ]
            continue
        sel = (t >= lo) & (t <= hi)
        entry: dict[str, Any] = {"count": int(sel.sum())}
        for name, v in sorted(cols.items()):
            w: F64 = v[sel][np.isfinite(v[sel])]
            if len(w):
                entry[name] = {
                    "first": _r(w[0]),
                    "last": _r(w[-1]),
                    "min": _r(w.min()),
                    "max": _r(w.max()),
                    "mean": _r(w.mean()),
                }
        out[topic] = entry
    return out


def _damage_report(damage: list[dict[str, Any]], t0: int, kept: dict[str, int]) -> dict[str, Any]:
    """``rec.damage`` for the metadata: times as s from ``t0`` (ns), byte and piece totals;
    ``kept``: messages kept per source topic (salvaged bags; empty: not listed)."""
    dropped = []
    for d in damage:
        entry = {k: v for k, v in d.items() if k not in ("from_ns", "to_ns")}
        if "from_ns" in d:
            entry["from_s"] = None if d["from_ns"] is None else _r((d["from_ns"] - t0) * 1e-9)
            entry["to_s"] = None if d["to_ns"] is None else _r((d["to_ns"] - t0) * 1e-9)
        dropped.append(entry)
    report = {
        "policy": "kept what validates (strict: false)",
        "pieces_dropped": sum(int(d.get("count", 0)) for d in damage),
        "bytes_dropped": sum(int(d.get("bytes", 0)) for d in damage),
        "messages_unusable": sorted(
            d["message"] for d in damage if d["kind"] == "message_unusable"
        ),
        "dropped": dropped,
    }
    if kept:
        report["messages_kept"] = kept
    return report


def build_flight(
    src: SourceConfig, path: Path, rec: SourceRecord, quality: QualityConfig
) -> FlightLog:
    """Cut ``rec`` to the selected segment, check and repair times, add the metadata.

    Args:
        src: The source's configuration (name, kind, map, segment).
        path: The source file (hashed for the metadata).
        rec: What the adapter read.
        quality: Thresholds of the timestamp checks.

    Returns:
        The flight, ready for :func:`impc.io.writer.write_flight`.

    Raises:
        LogError: Nothing left after segment selection, no IMU sample in the segment, no IMU
            stamp within the stamp range, or (``strict``) any stamp beyond it; otherwise
            those samples are dropped and counted in the topic's report.
    """
    lo, hi, seg_info = _segment(src, rec, path)
    t0 = int(rec.series["imu"].t_ns.min())
    series: dict[str, Series] = {}
    reports: dict[str, Any] = {}
    for fld in SERIES_FIELDS:
        if fld not in rec.series:
            continue
        s = rec.series[fld]
        inside = np.flatnonzero((s.t_ns >= lo) & (s.t_ns <= hi))
        if len(inside) == 0:
            continue
        raw_t = s.t_ns[inside]
        held = in_stamp_range(raw_t)
        n_out = int((~held).sum())
        if n_out and src.strict:
            raise LogError(f"topic {_TOPIC_OF[fld]}: {n_out} stamps outside [0, 2**31 s) "
                           "(strict: true)", path)  # fmt: skip
        inside, raw_t = inside[held], raw_t[held]
        if len(inside) == 0 and fld == "imu":
            raise LogError(f"topic {_TOPIC_OF[fld]}: every stamp outside [0, 2**31 s)", path)
        reports[_TOPIC_OF[fld]] = assess(raw_t, t0, quality)
        if n_out:  # a damaged stamp (a flipped byte): the message is dropped, and said so
            reports[_TOPIC_OF[fld]]["stamps_out_of_range_dropped"] = n_out
        if len(inside) == 0:
            continue
        series[fld] = _cut(s, inside[repair_order(raw_t)])
    if rec.damage:
        reports["source_damage"] = _damage_report(rec.damage, t0, rec.damage_kept)
    present = [_TOPIC_OF[f] for f in SERIES_FIELDS if f in series]
    topic_map = {
        src_t: _TOPIC_OF[fld]
        for fld, topics in sorted(rec.source_topics.items())
        if fld in series
        for src_t in topics
    }
    meta: dict[str, Any] = {
        "source": {
            "name": src.name,
            "file": src.file.as_posix(),
            "kind": src.kind,
            "sha256": file_sha256(path),
        },
        "ingest": {
            "software_version": impc.__version__,
            "topic_map": topic_map,
            "topic_map_configured": src.topics,
            "segment": seg_info,
            "quality_thresholds": quality.model_dump(),
            "time_origin": "source clock (ns); reported instants are s from the first IMU sample",
            "t0_ns": t0,
        },
        "topics_present": present,
        "topics_missing": [s.topic for s in schema.TOPICS if s.topic not in present],
        "has_ground_truth": "ground_truth" in series,
        "source_notes": rec.notes,
        "quality": reports,
        "logger_dropouts": rec.logger_dropouts,
        "context": _aux_summary(rec, lo, hi, t0),
        "vehicle": "unknown (real log): mass, inertia and control scales are to be learned",
    }
    return FlightLog(metadata=meta, **series)  # type: ignore[arg-type]


def ingest_source(src: SourceConfig, path: Path, quality: QualityConfig) -> FlightLog:
    """Read one source and build its flight (no writing).

    Args:
        src: The source's configuration.
        path: The source file resolved against the repo root.
        quality: Thresholds of the timestamp checks.
    """
    return build_flight(src, path, read_source(src, path), quality)


__all__ = ["build_flight", "ingest_source", "read_source"]
