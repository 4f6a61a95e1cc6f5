"""Write a :class:`~impc.io.flight.FlightLog` as a rosbag2 folder with one MCAP file.

Layout: ``<out_dir>/metadata.yaml`` + ``<out_dir>/flight.mcap``; ROS 2 profile, CDR
messages of standard types, zstd-compressed MCAP chunks, every topic of
:mod:`impc.io.schema` the flight has, messages in time order, plus ``/tf`` derived from the
estimate and the ground truth (schema version 2).

Decisions (evidence from the installed sources of rosbags 0.11.9 and mcap 1.6.0):

* **Compression: zstd MCAP chunks, not ``.mcap.zstd``.** rosbags' own MCAP storage does
  support chunk compression (``CompressionMode.STORAGE`` → ``zstd`` chunks), and a file
  with compressed chunks stays directly readable by Foxglove, ``ros2 bag`` and every MCAP
  reader, unlike rosbag2 file-level compression which wraps the whole file and must be
  decompressed first. ``metadata.yaml`` then says ``compression_mode: ''`` as ``ros2 bag``
  does for storage-level compression.
* **Container: the ``mcap`` package's writer behind rosbags' Writer.** rosbags' MCAP storage
  writes exactly one metadata record (``rosbag2``) and has no way to add another, but the
  flight metadata must also be an MCAP metadata record (:data:`~impc.io.schema.
  MCAP_METADATA_NAME`). So rosbags' ``Writer`` (folder, ``metadata.yaml``, message
  definitions, RIHS01 type hashes, QoS, counts) runs with a storage plugin of ours,
  :class:`_McapStorage`, plugged in through its ``STORAGE_PLUGINS`` table; it writes the
  container with ``mcap.writer.Writer`` (zstd chunks, full summary and indexes), plus the
  ``rosbag2``/``serialized_metadata`` record that rosbag2 and rosbags write. Tests prove
  ``rosbags.highlevel.AnyReader`` and ``mcap_ros2`` read the result.
* **metadata.yaml version 8.** rosbags writes only 8 or 9. rosbag2 parses fields by
  version (``version >= 6`` custom_data, ``>= 7`` type_description_hash, ``>= 8``
  ros_distro), and version 9 turns ``offered_qos_profiles`` from a YAML string into a
  YAML list, which readers before Kilted parse as a string and fail on. Version 8 keeps
  the string form, is Jazzy's native version, is read in full by Iron/Jazzy and newer and
  keeps the fields Humble knows (up to version 5) where Humble expects them; custom_data
  needs version >= 6, which 8 satisfies. Humble ignores custom_data, so the MCAP metadata
  record carries the same YAML for such tools.
* **Deterministic.** No wall-clock time, host or random name: the MCAP header's library
  string is fixed, the file name is :data:`~impc.io.schema.MCAP_FILE_NAME` (rosbags would
  name it after the temporary folder), times come from the messages, YAML keys are sorted.
* **Fast.** Messages are serialised by :mod:`impc.io.cdr` (vectorised, byte-identical to
  ``Typestore.serialize_cdr``); the per-message cost left is the container's record write.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt
import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2 import writer as _rosbags_writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.metadata import dump_qos_v8
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from impc.errors import LogError
from impc.io import cdr
from impc.io.atomic import atomic_dir
from impc.io.columns import SeriesError, series_to_block
from impc.io.flight import FlightLog
from impc.io.schema import (
    CUSTOM_DATA_KEY,
    MCAP_FILE_NAME,
    MCAP_METADATA_NAME,
    MCAP_PROFILE,
    MESSAGE_ENCODING,
    META_SCHEMA_VERSION,
    MSG_TF,
    ROSBAG2_METADATA_VERSION,
    SCHEMA_VERSION,
    TF_POSE,
    TF_SOURCES,
    TOPIC_IMU,
    TOPIC_SPECS,
    TOPIC_TF,
    TOPICS,
    MsgKind,
)

LIBRARY = f"impc-pipeline (schema {SCHEMA_VERSION})"
"""MCAP header library string: fixed, so the bytes do not depend on installed versions."""
CHUNK_SIZE = 1 << 20
"""Uncompressed MCAP chunk size (bytes) before a chunk is closed and compressed."""
ROSBAG2_RECORD = "rosbag2"
DEFAULT_QOS = Qos(
    history=QosHistory.KEEP_LAST,
    depth=10,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=QosTime(0, 0),
    lifespan=QosTime(0, 0),
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=QosTime(0, 0),
    avoid_ros_namespace_conventions=False,
)
"""Offered QoS recorded for every topic (what ``ros2 bag play`` republishes with)."""


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Humble typestore (these four message types are unchanged up to Rolling)."""
    return get_typestore(Stores.ROS2_HUMBLE)


@functools.cache
def _definition(msgtype: str) -> tuple[str, str]:
    """(message definition, RIHS01 hash) of ``msgtype``: what rosbags' ``add_connection``
    derives from the typestore for every connection of every bag, the same strings each time."""
    store = typestore()
    return store.generate_msgdef(msgtype, ros_version=2)[0], store.hash_rihs01(msgtype)


def _memoised_qos_dump(dump: Callable[[list[Qos]], str]) -> Callable[[list[Qos]], str]:
    """``dump`` (rosbags' ``dump_qos_v8``) remembered per QoS list.

    rosbags renders a connection's QoS profiles to YAML with a new ruamel emitter twice per
    connection (``add_connection`` and ``close``), ~5 ms each: with 7 connections a flight,
    a third of ``generate``. The profiles are frozen dataclasses and the text depends on
    nothing else, so the remembered text is the same string (a test).
    """
    texts: dict[tuple[Qos, ...], str] = {}

    def dump_qos(qos: list[Qos]) -> str:
        key = tuple(qos)
        if key not in texts:
            texts[key] = dump(qos)
        return texts[key]

    return dump_qos


# rosbags' writer looks the function up in its module at each call: remember it there.
_rosbags_writer.dump_qos_v8 = _memoised_qos_dump(dump_qos_v8)  # type: ignore[attr-defined,assignment]


class _McapStorage:
    """rosbags storage plugin that writes the MCAP container with ``mcap.writer.Writer``.

    Implements rosbags' ``StorageWriter`` protocol; ``flight_yaml`` (set before close) is
    written as the :data:`MCAP_METADATA_NAME` metadata record.
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        self.path = path / MCAP_FILE_NAME
        self.flight_yaml: str | None = None
        self._file: IO[bytes] = self.path.open("xb")
        zstd = compression == CompressionMode.STORAGE
        self._mcap = McapWriter(
            self._file,
            chunk_size=CHUNK_SIZE,
            compression=CompressionType.ZSTD if zstd else CompressionType.NONE,
        )
        self._mcap.start(profile=MCAP_PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}

    def add_msgtype(self, connection: Connection) -> None:
        is_msg = connection.msgdef.format == MessageDefinitionFormat.MSG
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            name=connection.msgtype,
            encoding="ros2msg" if is_msg else "ros2idl",
            data=connection.msgdef.data.encode(),
        )

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        assert isinstance(connection.ext, ConnectionExtRosbag2)
        self._channels[connection.id] = self._mcap.register_channel(
            topic=connection.topic,
            message_encoding=connection.ext.serialization_format,
            schema_id=self._schemas[connection.msgtype],
            metadata={"offered_qos_profiles": offered_qos_profiles},
        )

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self._mcap.add_message(self._channels[connection.id], timestamp, bytes(data), timestamp)

    def close(self, version: int, metadata: str) -> None:
        del version  # carried inside ``metadata``
        if self.flight_yaml is not None:
            self._mcap.add_metadata(MCAP_METADATA_NAME, {CUSTOM_DATA_KEY: self.flight_yaml})
        self._mcap.add_metadata(ROSBAG2_RECORD, {"serialized_metadata": metadata})
        self._mcap.finish()  # type: ignore[no-untyped-call]
        self._file.close()

    def abort(self) -> None:
        self._file.close()


class _BagWriter(Writer):
    """rosbags' rosbag2 Writer with our MCAP storage plugin."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage}  # noqa: RUF012


def metadata_yaml(metadata: dict[str, Any]) -> str:
    """The flight metadata as YAML text, keys sorted (deterministic).

    Raises:
        TypeError: The dict holds something plain YAML cannot represent (numpy scalars,
            objects).
    """
    try:
        return yaml.safe_dump(metadata, sort_keys=True, allow_unicode=True, width=1000)
    except yaml.YAMLError as err:
        raise TypeError(" ".join(str(err).split())) from None


Encoded = list[tuple[str, str, npt.NDArray[np.void]]]
"""(topic, message type, serialised messages) per message series, in registration order."""


def _encoded(out_dir: Path, flight: FlightLog) -> Encoded:
    """Validate every present topic and serialise it, then ``/tf`` from the odometry topics.

    Raises:
        LogError: Naming the topic.
    """
    if flight.imu is None:
        raise LogError(f"topic {TOPIC_IMU} is missing", out_dir)
    encoded: Encoded = []
    poses: dict[str, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]] = {}
    for spec in TOPICS:
        series = getattr(flight, spec.field)
        if series is None:
            continue
        try:
            t_ns, block = series_to_block(spec, series)
        except SeriesError as err:
            raise LogError(f"topic {spec.topic}: {err}", out_dir) from None
        if spec.topic == TOPIC_IMU and t_ns.size == 0:
            raise LogError(f"topic {spec.topic} has no messages", out_dir)
        arr = cdr.encode(spec.kind, t_ns, block, spec.frame_id, spec.child_frame_id)
        encoded.append((spec.topic, spec.msgtype, arr))
        poses[spec.topic] = (t_ns, block)
    for source, child in TF_SOURCES:
        if source in poses:
            t_ns, block = poses[source]
            frame = TOPIC_SPECS[source].frame_id
            tf = cdr.encode(MsgKind.TF, t_ns, block[:, TF_POSE], frame, child)
            encoded.append((TOPIC_TF, MSG_TF, tf))
    return encoded


def write_flight(out_dir: Path, flight: FlightLog) -> None:
    """Write one flight as a rosbag2 folder, atomically and deterministically.

    Args:
        out_dir: Folder to create or replace (``metadata.yaml`` + ``flight.mcap``).
        flight: The flight. ``flight.metadata`` must be plain YAML data; the writer adds
            ``schema_version`` (:data:`~impc.io.schema.SCHEMA_VERSION`) to a copy.

    Raises:
        LogError: A topic with bad times (duplicated, decreasing, negative), NaN/inf or a
            wrong shape; no ``/imu``; metadata that is not plain YAML. Nothing is written.
    """
    out_dir = Path(out_dir)
    meta = {**flight.metadata, META_SCHEMA_VERSION: SCHEMA_VERSION}
    try:
        meta_text = metadata_yaml(meta)
    except TypeError as err:
        raise LogError(f"flight metadata is not plain YAML: {err}", out_dir) from None
    encoded = _encoded(out_dir, flight)

    # Interleave all topics by time (ties by schema order) into one message sequence.
    # t_all, topic_all: (N,) over every message; blobs[i] is message i's bytes.
    times = [np.asarray(a["sec"], np.int64) * 1_000_000_000 + a["nanosec"] for *_, a in encoded]
    t_all = np.concatenate(times)
    topic_all = np.concatenate([np.full(len(t), i) for i, t in enumerate(times)])
    blobs: list[bytes] = []
    for *_, arr in encoded:
        raw, size = arr.tobytes(), arr.dtype.itemsize
        blobs.extend(raw[j : j + size] for j in range(0, len(raw), size))
    order = np.lexsort((topic_all, t_all)).tolist()
    t_list, topic_list = t_all.tolist(), topic_all.tolist()

    with atomic_dir(out_dir) as tmp:
        tmp.rmdir()  # rosbags creates the bag folder itself
        bag = _BagWriter(tmp, version=ROSBAG2_METADATA_VERSION, storage_plugin=StoragePlugin.MCAP)
        bag.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        bag.set_custom_data(CUSTOM_DATA_KEY, meta_text)
        with bag:
            storage = bag.storage
            assert isinstance(storage, _McapStorage)
            storage.flight_yaml = meta_text
            by_topic = {}  # one connection per topic; /tf has two series
            for topic, msgtype, _ in encoded:
                if topic not in by_topic:
                    msgdef, rihs01 = _definition(msgtype)
                    by_topic[topic] = bag.add_connection(
                        topic,
                        msgtype,
                        msgdef=msgdef,
                        rihs01=rihs01,
                        serialization_format=MESSAGE_ENCODING,
                        offered_qos_profiles=[DEFAULT_QOS],
                    )
            conns = [by_topic[topic] for topic, *_ in encoded]
            write = bag.write
            for i in order:
                write(conns[topic_list[i]], t_list[i], blobs[i])


__all__ = ["CHUNK_SIZE", "DEFAULT_QOS", "LIBRARY", "metadata_yaml", "typestore", "write_flight"]
