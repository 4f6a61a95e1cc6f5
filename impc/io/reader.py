"""Read flights written by :mod:`impc.io.writer`: into polars frames or a FlightLog.

A flight is given as its rosbag2 folder or as the ``.mcap`` file inside it. The reader
checks ``metadata.yaml`` (storage, files, flight metadata, schema version), pulls raw message
bytes with :func:`impc.io.mcap_scan.scan_mcap` and decodes each topic in one vectorised call
(:func:`impc.io.cdr.decode`). Every failure is a one-line :class:`~impc.errors.LogError`
naming the file: truncated or corrupt MCAP, no ``metadata.yaml``, not an impc flight, a
schema version newer than :data:`~impc.io.schema.SCHEMA_VERSION`, a required topic missing,
duplicated or decreasing timestamps.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import polars as pl
import yaml

from impc.arrays import F64, I64
from impc.errors import LogError
from impc.io import cdr
from impc.io.columns import SeriesError, block_to_columns, check_times, columns_to_series
from impc.io.flight import FlightLog
from impc.io.mcap_scan import McapScanError, scan_mcap
from impc.io.schema import (
    CUSTOM_DATA_KEY,
    MCAP_METADATA_NAME,
    MCAP_PROFILE,
    MESSAGE_ENCODING,
    META_SCHEMA_VERSION,
    REQUIRED_TOPICS,
    ROSBAG2_METADATA_FILE,
    SCHEMA_VERSION,
    TOPIC_SPECS,
    TopicSpec,
)

_YamlLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when available


def _load_yaml(text: str) -> Any:
    return yaml.load(text, Loader=_YamlLoader)


@dataclass(frozen=True)
class FlightMetadata:
    """The flight metadata of a log.

    Attributes:
        schema_version: Schema version the log was written with (<= ``SCHEMA_VERSION``).
        raw: The whole metadata dict as written (``schema_version`` included).
    """

    schema_version: int
    raw: dict[str, Any]

    @classmethod
    def from_yaml(cls, text: str, where: Path) -> FlightMetadata:
        """Parse and check the metadata YAML; ``where`` names the file in errors.

        Raises:
            LogError: Not YAML, not a mapping, no integer schema version, or a version
                from the future.
        """
        try:
            raw = _load_yaml(text)
        except (yaml.YAMLError, RecursionError):
            raise LogError("flight metadata is not valid YAML", where) from None
        if not isinstance(raw, dict):
            raise LogError("flight metadata is not a mapping", where)
        version = raw.get(META_SCHEMA_VERSION)
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise LogError(f"flight metadata has no valid {META_SCHEMA_VERSION}", where)
        if version > SCHEMA_VERSION:
            raise LogError(
                f"schema version {version} is newer than this reader's {SCHEMA_VERSION}; "
                "upgrade impc-pipeline",
                where,
            )
        return cls(schema_version=version, raw=raw)


@dataclass(frozen=True)
class FlightData:
    """A flight as polars frames.

    Attributes:
        path: The flight's rosbag2 folder.
        metadata: Its flight metadata.
        topics: Topic name -> frame with ``spec.column_names`` columns (``t_ns`` Int64,
            values Float64), for every schema topic the log has.
    """

    path: Path
    metadata: FlightMetadata
    topics: dict[str, pl.DataFrame]


@dataclass(frozen=True)
class _Bag:
    folder: Path
    mcap: Path
    metadata_text: str


def _locate(path: Path) -> tuple[Path, Path]:
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise LogError("not a flight: expected a rosbag2 folder or its .mcap file", path)
        return path.parent, path.parent / ROSBAG2_METADATA_FILE
    if path.is_dir():
        return path, path / ROSBAG2_METADATA_FILE
    raise LogError("no such flight (neither folder nor .mcap file)", path)


def _open_bag(path: Path) -> _Bag:
    folder, meta_path = _locate(path)
    if not meta_path.is_file():
        raise LogError(f"not a rosbag2 flight: {ROSBAG2_METADATA_FILE} missing", folder)
    try:
        doc = _load_yaml(meta_path.read_text("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError):
        raise LogError("not valid YAML", meta_path) from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogError("not rosbag2 metadata (no rosbag2_bagfile_information)", meta_path)
    if info.get("storage_identifier") != "mcap":
        raise LogError(f"storage {info.get('storage_identifier')!r} is not mcap", meta_path)
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or len(files) != 1 or not str(files[0]).endswith(".mcap"):
        raise LogError(f"expected one uncompressed .mcap file, got {files!r}", meta_path)
    custom = info.get("custom_data")
    if not isinstance(custom, dict) or not isinstance(custom.get(CUSTOM_DATA_KEY), str):
        raise LogError(f"not an impc flight: custom_data has no {CUSTOM_DATA_KEY!r}", meta_path)
    mcap = folder / str(files[0])
    if not mcap.is_file():
        raise LogError(f"{mcap.name} listed in {ROSBAG2_METADATA_FILE} is missing", folder)
    return _Bag(folder=folder, mcap=mcap, metadata_text=custom[CUSTOM_DATA_KEY])


def read_metadata(path: Path) -> FlightMetadata:
    """Read only the flight metadata (from ``metadata.yaml``; no message is read).

    Args:
        path: Rosbag2 folder or its ``.mcap`` file.

    Raises:
        LogError: Not an impc flight, or a schema version from the future.
    """
    bag = _open_bag(path)
    return FlightMetadata.from_yaml(bag.metadata_text, bag.folder / ROSBAG2_METADATA_FILE)


def _check_required(found: Collection[str], require: Collection[str], where: Path) -> None:
    for topic in require:
        if topic not in TOPIC_SPECS:
            raise LogError(f"unknown required topic {topic!r}", where)
        if topic not in found:
            raise LogError(f"required topic {topic} missing", where)


def _decode(
    path: Path, require: Collection[str]
) -> tuple[Path, FlightMetadata, dict[str, tuple[I64, F64]]]:
    """Decode a flight into per-topic ``(t_ns (m,), float block (m, k))``."""
    bag = _open_bag(path)
    meta = FlightMetadata.from_yaml(bag.metadata_text, bag.folder / ROSBAG2_METADATA_FILE)
    try:
        raw = scan_mcap(bag.mcap)
    except McapScanError as err:
        raise LogError(str(err), bag.mcap) from None
    except OSError as err:
        raise LogError(f"cannot read: {err.strerror}", bag.mcap) from None
    if raw.profile != MCAP_PROFILE:
        raise LogError(f"MCAP profile {raw.profile!r} is not {MCAP_PROFILE!r}", bag.mcap)
    record = raw.metadata.get(MCAP_METADATA_NAME, {}).get(CUSTOM_DATA_KEY)
    if record is not None and record != bag.metadata_text:
        raise LogError(
            f"MCAP record {MCAP_METADATA_NAME} disagrees with {ROSBAG2_METADATA_FILE}", bag.mcap
        )
    blocks: dict[str, tuple[I64, F64]] = {}
    for channel in raw.channels.values():
        spec = TOPIC_SPECS.get(channel.topic)
        if spec is None:
            continue  # not a schema topic
        where = f"topic {spec.topic}"
        if spec.topic in blocks:
            raise LogError(f"{where} is on more than one channel", bag.mcap)
        if channel.schema_name != spec.msgtype or channel.message_encoding != MESSAGE_ENCODING:
            raise LogError(
                f"{where} is {channel.schema_name or 'schemaless'} "
                f"({channel.message_encoding}), expected {spec.msgtype} ({MESSAGE_ENCODING})",
                bag.mcap,
            )
        try:
            t_ns, block = cdr.decode(spec.kind, channel.data, channel.lengths)
            check_times(t_ns)
        except (cdr.CdrLayoutError, SeriesError) as err:
            raise LogError(f"{where}: {err}", bag.mcap) from None
        blocks[spec.topic] = (t_ns, block)
    _check_required(blocks, require, bag.mcap)
    return bag.folder, meta, blocks


def _frame(spec: TopicSpec, t_ns: I64, block: F64) -> pl.DataFrame:
    columns = block_to_columns(spec, t_ns, block)
    schema = {n: (pl.Int64 if n == "t_ns" else pl.Float64) for n in columns}
    return pl.DataFrame(columns, schema=schema)


def read_flight_data(path: Path, *, require: Collection[str] = REQUIRED_TOPICS) -> FlightData:
    """Read a flight into polars frames plus its metadata.

    Args:
        path: Rosbag2 folder or its ``.mcap`` file.
        require: Topics that must be present (default: ``/imu``).

    Returns:
        The folder, typed metadata and one frame per present schema topic.

    Raises:
        LogError: See the module docstring.
    """
    folder, meta, blocks = _decode(Path(path), require)
    topics = {topic: _frame(TOPIC_SPECS[topic], *tb) for topic, tb in blocks.items()}
    return FlightData(path=folder, metadata=meta, topics=topics)


def read_topics(
    path: Path, *, require: Collection[str] = REQUIRED_TOPICS
) -> dict[str, pl.DataFrame]:
    """Read a flight's topics as polars frames with unit-named columns.

    Args:
        path: Rosbag2 folder or its ``.mcap`` file.
        require: Topics that must be present (default: ``/imu``).

    Returns:
        Topic -> frame (``t_ns`` Int64 then the topic's Float64 columns).

    Raises:
        LogError: See the module docstring.
    """
    return read_flight_data(path, require=require).topics


def read_flight(path: Path, *, require: Collection[str] = REQUIRED_TOPICS) -> FlightLog:
    """Read a flight into a :class:`~impc.io.flight.FlightLog` (exact round trip).

    Args:
        path: Rosbag2 folder or its ``.mcap`` file.
        require: Topics that must be present (default: ``/imu``).

    Returns:
        The FlightLog; topics the log lacks are ``None``; ``metadata`` is the raw dict.

    Raises:
        LogError: See the module docstring.
    """
    _, meta, blocks = _decode(Path(path), require)
    series: dict[str, Any] = {}
    for topic, (t_ns, block) in blocks.items():
        spec = TOPIC_SPECS[topic]
        series[spec.field] = columns_to_series(spec, block_to_columns(spec, t_ns, block), block)
    return FlightLog(metadata=meta.raw, **series)


def find_flights(folder: Path) -> list[Path]:
    """The flights directly inside ``folder``, sorted by name.

    A flight is a sub-folder with ``metadata.yaml``; hidden entries (``.x``, e.g. the
    temporary folders of an interrupted write) are skipped.

    Raises:
        LogError: ``folder`` is not a folder, or holds no flight.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise LogError("not a folder of flights", folder)
    flights = sorted(
        (p for p in folder.iterdir() if not p.name.startswith(".") and p.is_dir()),
        key=lambda p: p.name,
    )
    flights = [p for p in flights if (p / ROSBAG2_METADATA_FILE).is_file()]
    if not flights:
        raise LogError(f"no flights (sub-folders with {ROSBAG2_METADATA_FILE})", folder)
    return flights


def read_flights(folder: Path, *, require: Collection[str] = REQUIRED_TOPICS) -> list[FlightLog]:
    """Read every flight of a folder, in :func:`find_flights` order.

    Args:
        folder: Folder whose sub-folders are flights.
        require: Topics every flight must have.

    Raises:
        LogError: From :func:`find_flights` or from any flight.
    """
    return [read_flight(p, require=require) for p in find_flights(folder)]


__all__ = [
    "FlightData",
    "FlightMetadata",
    "find_flights",
    "read_flight",
    "read_flight_data",
    "read_flights",
    "read_metadata",
    "read_topics",
]
