"""Map FlightLog series to message float blocks and unit-named columns, and back.

The writer turns a series into the (n, k) float64 block of its message type
(:func:`series_to_block`); the reader turns decoded blocks into polars columns
(:func:`block_to_columns`) and columns into series (:func:`columns_to_series`). The
index tables live in :mod:`impc.io.schema`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from impc.arrays import F64, I64
from impc.io.flight import ImuSeries, PoseSeries, StateSeries, WrenchSeries
from impc.io.schema import (
    FLOAT_COUNT,
    IMU_ACCEL_COV,
    IMU_GYRO_COV,
    IMU_ORIENTATION_COV_INDEX,
    IMU_ORIENTATION_W_INDEX,
    SERIES_FIELDS,
    TIME_COLUMN,
    MsgKind,
    TopicSpec,
)

Series = ImuSeries | StateSeries | WrenchSeries | PoseSeries

SERIES_TYPES: Mapping[MsgKind, type[Series]] = {
    MsgKind.IMU: ImuSeries,
    MsgKind.ODOMETRY: StateSeries,
    MsgKind.WRENCH: WrenchSeries,
    MsgKind.POSE: PoseSeries,
}
_MAX_T_NS = (2**31 - 1) * 1_000_000_000  # header.stamp.sec is int32: the latest time held


def in_stamp_range(t_ns: I64) -> npt.NDArray[np.bool_]:
    """Which of ``t_ns`` (n,) a flight can hold: within ``[0, 2**31 s)`` (header.stamp)."""
    out: npt.NDArray[np.bool_] = (t_ns >= 0) & (t_ns <= _MAX_T_NS)
    return out


class SeriesError(ValueError):
    """A series that cannot be logged; the message names the problem in one line."""


def check_times(t_ns: npt.NDArray[np.generic]) -> I64:
    """Validate message times.

    Args:
        t_ns: (n,) integer nanoseconds.

    Returns:
        ``t_ns`` as int64.

    Raises:
        SeriesError: Not 1-D integers, negative, beyond the int32-seconds stamp range,
            duplicated or not increasing.
    """
    t = np.asarray(t_ns)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise SeriesError(f"t_ns must be 1-D integers, got shape {t.shape} dtype {t.dtype}")
    t = t.astype(np.int64)
    if not in_stamp_range(t).all():
        raise SeriesError("t_ns outside [0, 2**31 s) (header.stamp range)")
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.flatnonzero(step <= 0)[0]) + 1
        what = "duplicated" if step[i - 1] == 0 else "not increasing"
        raise SeriesError(f"timestamps {what} at index {i} (t_ns={int(t[i])})")
    return t


def _checked(name: str, value: object, shape: tuple[int, ...]) -> F64:
    arr = np.asarray(value)
    if arr.shape != shape:
        raise SeriesError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise SeriesError(f"{name} has dtype {arr.dtype}, expected real numbers")
    out = arr.astype(np.float64)
    if not np.isfinite(out).all():
        raise SeriesError(f"{name} contains NaN or inf")
    return out


def series_to_block(spec: TopicSpec, series: Series) -> tuple[I64, F64]:
    """Validate a series and lay it out as its message type's float block.

    Args:
        spec: The topic.
        series: The FlightLog series of that topic.

    Returns:
        ``(t_ns, block)``: (n,) int64 times and the (n, k) float64 block.

    Raises:
        SeriesError: Wrong type, shape, dtype, NaN/inf, or bad times.
    """
    expected = SERIES_TYPES[spec.kind]
    if not isinstance(series, expected):
        raise SeriesError(f"expected {expected.__name__}, got {type(series).__name__}")
    t = check_times(series.t_ns)
    n = t.shape[0]
    block = np.zeros((n, FLOAT_COUNT[spec.kind]))
    index = {c.name: c.index for c in spec.columns}
    for attr, names in SERIES_FIELDS[spec.kind]:
        values = _checked(attr, getattr(series, attr), (n, len(names)))
        block[:, [index[name] for name in names]] = values
    if isinstance(series, ImuSeries):
        block[:, IMU_ORIENTATION_W_INDEX] = 1.0  # identity: orientation not provided
        block[:, IMU_ORIENTATION_COV_INDEX] = -1.0
        block[:, IMU_GYRO_COV] = _checked("gyro_cov", series.gyro_cov, (3, 3)).ravel()
        block[:, IMU_ACCEL_COV] = _checked("accel_cov", series.accel_cov, (3, 3)).ravel()
    return t, block


def block_to_columns(spec: TopicSpec, t_ns: I64, block: F64) -> dict[str, npt.NDArray[np.generic]]:
    """Pick the topic's columns out of decoded float blocks.

    Args:
        spec: The topic.
        t_ns: (n,) message times.
        block: (n, k) float blocks.

    Returns:
        Column name -> (n,) array, in ``spec.column_names`` order.
    """
    out: dict[str, npt.NDArray[np.generic]] = {TIME_COLUMN: t_ns}
    for column in spec.columns:
        out[column.name] = np.ascontiguousarray(block[:, column.index])
    return out


def columns_to_series(
    spec: TopicSpec, columns: Mapping[str, npt.NDArray[np.generic]], block: F64 | None = None
) -> Series:
    """Build the FlightLog series of a topic from its columns.

    Args:
        spec: The topic.
        columns: Column name -> (n,) array (from :func:`block_to_columns`).
        block: (n, k) float blocks; for ``/imu`` the covariances come from its first row
            (zeros when there are no messages).

    Returns:
        The series (an :class:`ImuSeries`, :class:`StateSeries`, ...).
    """
    fields: dict[str, object] = {"t_ns": np.asarray(columns[TIME_COLUMN], np.int64)}
    for attr, names in SERIES_FIELDS[spec.kind]:
        fields[attr] = np.stack([np.asarray(columns[n], np.float64) for n in names], axis=1)
    if spec.kind is MsgKind.IMU:
        first = block[0] if block is not None and block.shape[0] else np.zeros(37)
        fields["gyro_cov"] = first[IMU_GYRO_COV].reshape(3, 3).copy()
        fields["accel_cov"] = first[IMU_ACCEL_COV].reshape(3, 3).copy()
    return SERIES_TYPES[spec.kind](**fields)  # type: ignore[arg-type]


__all__ = [
    "SERIES_TYPES",
    "Series",
    "SeriesError",
    "block_to_columns",
    "check_times",
    "columns_to_series",
    "in_stamp_range",
    "series_to_block",
]
