"""Hostile inputs: length fields past the end of the file, YAML bombs, corrupted times."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from impc.config import read_yaml
from impc.errors import ConfigError, LogError
from impc.ingest.bag_check import check_bag
from impc.ingest.quality import assess
from impc.ingest.sources import QualityConfig
from impc.io.reader import read_flight
from impc.stages.ingest import ingest_file

from .conftest import BagFactory


def _first_chunk_ros1(raw: bytes) -> int:
    """Offset of the data-length field of the first chunk record of a ROS 1 bag."""
    pos = 13
    while True:
        hlen = struct.unpack_from("<I", raw, pos)[0]
        if b"op=\x05" in raw[pos + 4 : pos + 4 + hlen]:
            return pos + 4 + hlen
        pos += 8 + hlen + struct.unpack_from("<I", raw, pos + 4 + hlen)[0]


def test_ros1_length_past_the_end(make_bag: BagFactory, tmp_path: Path) -> None:
    bag = make_bag("ros1")
    raw = bytearray(bag.read_bytes())
    check_bag(bag)  # sound
    struct.pack_into("<I", raw, _first_chunk_ros1(bytes(raw)), 0xFFFFFFF0)  # 4 GiB chunk
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(raw))
    with pytest.raises(LogError, match=r"not a readable bag \(framing: record data at byte"):
        ingest_file(bad, "ros1", tmp_path / "out", strict=True)
    assert not (tmp_path / "out").exists()
    # Salvage resynchronises on the (uncompressed) chunk's own records: nothing is lost.
    flight = read_flight(ingest_file(bad, "ros1", tmp_path / "out"))
    assert len(flight.imu.t_ns) == 40
    (entry,) = flight.metadata["quality"]["source_damage"]["dropped"]
    assert entry["kind"] == "chunk's data length runs past the end of the file"
    assert entry["messages_lost"] == {}
    assert entry["time_range_from"] == "index records"


def test_mcap_length_past_the_end(make_bag: BagFactory, tmp_path: Path) -> None:
    folder = make_bag("mcap")
    (mcap,) = folder.glob("*.mcap")
    check_bag(folder)
    raw = bytearray(mcap.read_bytes())
    struct.pack_into("<Q", raw, 8 + 1, 1 << 48)  # the header record's length
    mcap.write_bytes(bytes(raw))
    with pytest.raises(LogError, match="states 281474976710656 bytes, past the end"):
        ingest_file(folder, "ros2", tmp_path / "out", strict=True)
    flight = read_flight(ingest_file(folder, "ros2", tmp_path / "out"))
    assert len(flight.imu.t_ns) == 40  # only the header record is dropped
    (entry,) = flight.metadata["quality"]["source_damage"]["dropped"]
    assert (entry["first_offset"], entry["kind"]) == (8, "record runs past the end")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('a: &a ["x", "x"]\nb: &b [*a, *a]\nc: [*b, *b]\n', "aliases are not allowed"),
        ("a: " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
        ("a: 1\n", None),
    ],
)
def test_yaml_bombs(tmp_path: Path, text: str, needle: str | None) -> None:
    p = tmp_path / "x.yaml"
    p.write_text(text)
    if needle is None:
        assert read_yaml(p) == {"a": 1}
        return
    with pytest.raises(ConfigError) as err:
        read_yaml(p)
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def test_yaml_not_utf8_and_too_big(tmp_path: Path) -> None:
    p = tmp_path / "x.yaml"
    p.write_bytes(b"a: \xff\xfe\n")
    with pytest.raises(ConfigError, match="not UTF-8 text"):
        read_yaml(p)
    p.write_bytes(b"# " + b"x" * (5 << 20))
    with pytest.raises(ConfigError, match="not a config file"):
        read_yaml(p)


def test_rate_changes_with_a_time_far_away() -> None:
    """One corrupted time 270 years on makes 8.6e9 one-second windows: the report is exact
    without materialising them (the dense count array asked numpy for 64 GiB)."""
    t = np.arange(2000, dtype=np.int64) * 5_000_000
    t[-1] = 8_606_378_888 * 10**9
    rep = assess(t, 0, QualityConfig())
    assert rep["rate_hz"] == 200.0
    # Windows 0-9 hold 200, ..., 200, 199 samples (nominal); then one empty run to the end.
    assert rep["rate_changes"] == {
        "count": 1,
        "runs": [{"from_s": 10.0, "to_s": 8_606_378_888.0, "rate_hz": 0.0}],
    }
    assert rep["gaps"]["count"] == 1
    assert rep["gaps"]["max_s"] == pytest.approx(8_606_378_888 - 9.99, abs=1e-6)
