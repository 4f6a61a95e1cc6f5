"""What an adapter hands the ingest stage: the source's series in project frames, plus context.

Adapters (:mod:`impc.ingest.ulog`, :mod:`impc.ingest.ros`) read a source file and return a
:class:`SourceRecord`: the flight series already converted to SI units and ENU/FLU, keyed by
the :class:`~impc.io.flight.FlightLog` field they fill, in the source's own sample order
(quality checks need that order; the stage sorts afterwards). Step-function flags (armed,
in air) drive segment selection; auxiliary series (battery, motors) are summarised into the
flight metadata for the selected segment.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from impc.arrays import F64, I64, Mask
from impc.errors import LogError
from impc.io.flight import ImuSeries, PoseSeries, StateSeries, WrenchSeries

Series = ImuSeries | StateSeries | WrenchSeries | PoseSeries

#: FlightLog fields an adapter may fill, in the order the metadata lists them.
SERIES_FIELDS = ("imu", "estimate", "ground_truth", "control", "reference", "disturbance")


@dataclass
class StepFlag:
    """A boolean signal that holds its value from each sample until the next one.

    ``t_ns`` (n,) sorted sample times; ``value`` (n,) the state from that time on. Before the
    first sample the flag is False.
    """

    t_ns: I64
    value: Mask

    def at(self, t_ns: I64) -> Mask:
        """Evaluate the flag at times ``t_ns`` (m,) -> (m,) bool."""
        idx = np.searchsorted(self.t_ns, t_ns, side="right") - 1
        out: Mask = np.where(idx >= 0, self.value[np.clip(idx, 0, None)], False)
        return out


@dataclass
class SourceRecord:
    """One source file, read and converted, before segment selection and quality checks."""

    series: dict[str, Series]
    """FlightLog field (``"imu"``, ``"estimate"``, ...) -> series in ENU/FLU, source order."""
    source_topics: dict[str, list[str]]
    """FlightLog field -> the source topics (or ULog messages) it was built from."""
    flags: dict[str, StepFlag] = field(default_factory=dict)
    """``"armed"`` / ``"in_air"`` where the source records them."""
    aux: dict[str, tuple[I64, dict[str, F64]]] = field(default_factory=dict)
    """Auxiliary topic -> (times (n,), field -> values (n,)), summarised into metadata."""
    notes: dict[str, Any] = field(default_factory=dict)
    """Source-specific, YAML-able facts (time alignment, control scaling, missing fields)."""
    logger_dropouts: list[dict[str, float]] = field(default_factory=list)
    """Dropouts the source's logger itself recorded: ``{"at_ns", "duration_s"}``."""
    damage: list[dict[str, Any]] = field(default_factory=list)
    """What the adapter dropped from a damaged source, YAML-able: ``kind``, what it names
    (``msg_id``, ``message``), ``count``, ``bytes``, and ``from_ns`` / ``to_ns`` where known
    (see :func:`impc.ingest.ulog_scan.summarise`). Empty for a sound source."""
    damage_kept: dict[str, int] = field(default_factory=dict)
    """Source topic -> messages kept, for a salvaged bag (:mod:`impc.ingest.bag_salvage`)."""


def file_sha256(path: Path) -> str:
    """SHA-256 of a file, or of a directory as the hash of its files' relative names and hashes.

    Args:
        path: A log file, or a rosbag2 folder.

    Returns:
        Lowercase hex digest (64 characters).
    """
    path = Path(path)
    if path.is_dir():
        outer = hashlib.sha256()
        for f in sorted(p for p in path.rglob("*") if p.is_file()):
            outer.update(f.relative_to(path).as_posix().encode())
            outer.update(bytes.fromhex(file_sha256(f)))
        return outer.hexdigest()
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_finite(values: F64, what: str, path: Path) -> None:
    """Raise :class:`LogError` naming ``what`` and the first bad sample if ``values`` has NaN/inf.

    Args:
        values: Samples, shape (n, ...) with the sample index first.
        what: Human name of the field, e.g. ``"sensor_combined.gyro_rad"``.
        path: The source file, for the message.
    """
    bad = ~np.isfinite(values)
    if bad.any():
        rows = np.flatnonzero(bad.reshape(len(values), -1).any(axis=1))
        raise LogError(
            f"{what} has {len(rows)} non-finite (NaN/inf) samples, first at index {rows[0]}",
            path,
        )


__all__ = [
    "SERIES_FIELDS",
    "Series",
    "SourceRecord",
    "StepFlag",
    "check_finite",
    "file_sha256",
]
