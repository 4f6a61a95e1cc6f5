"""What the writer remembers across flights (QoS YAML, message definitions) changes no byte."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pytest
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import writer as rosbags_writer
from rosbags.rosbag2.metadata import dump_qos_v8

from impc.io import writer
from impc.io.writer import DEFAULT_QOS, write_flight


def _digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_the_remembered_qos_yaml_is_rosbags_own() -> None:
    other = Qos(QosHistory.KEEP_ALL, 10, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL,
                QosTime(1, 2), QosTime(3, 4), QosLiveliness.MANUAL_BY_TOPIC, QosTime(5, 6),
                True)  # fmt: skip
    for qos in ([DEFAULT_QOS], [other], [DEFAULT_QOS, other], []):
        text = rosbags_writer.dump_qos_v8(qos)  # type: ignore[attr-defined]
        assert text == dump_qos_v8(qos)
        assert rosbags_writer.dump_qos_v8(list(qos)) is text  # type: ignore[attr-defined]
    assert "history: 1" in rosbags_writer.dump_qos_v8([DEFAULT_QOS])  # type: ignore[attr-defined]


def test_a_flight_is_the_same_bytes_as_with_rosbags_deriving_everything(
    tmp_path: Path, make_flight: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_flight(tmp_path / "remembered", make_flight())
    monkeypatch.setattr(rosbags_writer, "dump_qos_v8", dump_qos_v8)

    def derived(msgtype: str) -> tuple[str, str]:
        store = writer.typestore()
        return store.generate_msgdef(msgtype, ros_version=2)[0], store.hash_rihs01(msgtype)

    monkeypatch.setattr(writer, "_definition", derived)
    write_flight(tmp_path / "derived", make_flight())
    assert _digests(tmp_path / "remembered") == _digests(tmp_path / "derived")
