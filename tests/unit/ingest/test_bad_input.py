"""Bad input: one-line error naming the file and the problem, exit code 1, no output."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.rosbag1 import Reader as Reader1
from typer.testing import CliRunner

from impc.cli import app
from impc.io.reader import read_flight

from .conftest import BagFactory

runner = CliRunner()


def _fails(args: list[str], needle: str, out: Path) -> str:
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    err = res.stderr.strip()
    assert err.startswith("error: "), err
    assert "\n" not in err, err
    assert needle in err, err
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}.tmp-*"))
    return err


def test_wrong_kind(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("ros1"), tmp_path / "out"
    err = _fails(["ingest", str(bag), "--kind", "ulog", "--out", str(out)], "ROS 1 bag", out)
    assert str(bag) in err


def test_truncated_bag(make_bag: BagFactory, tmp_path: Path) -> None:
    """--strict refuses a cut bag; without it, the whole message records before the cut are
    kept (salvage resynchronises on the records inside the cut, uncompressed chunk)."""
    bag, out = make_bag("ros1"), tmp_path / "out"
    cut = tmp_path / "cut.bag"
    at = bag.stat().st_size // 2
    cut.write_bytes(bag.read_bytes()[:at])
    args = ["ingest", str(cut), "--kind", "ros1", "--out", str(out)]
    _fails([*args, "--strict"], "not a readable bag (framing: record data at byte", out)
    with Reader1(bag) as r:  # message records and where each ends, from rosbags' index
        ((pos, chunk),) = r.chunks.items()
        offs = sorted((e.offset, c) for c, es in r.indexes.items() for e in es)
        ends = [o for o, _ in offs[1:]] + [chunk.datasize]
        imu = next(c.id for c in r.connections if c.topic == "/imu/data")
        whole = [c for (_, c), end in zip(offs, ends, strict=True) if chunk.datapos + end <= at]
    assert runner.invoke(app, args).exit_code == 0
    flight = read_flight(out)
    assert len(flight.imu.t_ns) == whole.count(imu) == 17
    rep = flight.metadata["quality"]["source_damage"]
    assert rep["messages_kept"] == {"/imu/data": 17, "/odom": len(whole) - 17}
    first, last = rep["dropped"]
    assert (first["kind"], first["first_offset"]) == (
        "chunk's data length runs past the end of the file",
        pos,
    )
    assert (last["kind"], last["end_offset"], last["after"]) == (
        "truncated (last record cut off)",
        at,
        "end of file",
    )


def test_no_imu_topic(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("ros1", imu=False, odom=False), tmp_path / "out"
    _fails(["ingest", str(bag), "--kind", "ros1", "--out", str(out)], "0 sensor_msgs/Imu", out)


def test_nan_sample(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("mcap", nan_at=17), tmp_path / "out"
    err = _fails(["ingest", str(bag), "--kind", "ros2", "--out", str(out)], "non-finite", out)
    assert "first at index 17" in err


def test_unknown_source_topic_in_map(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("ros1"), tmp_path / "out"
    args = ["ingest", str(bag), "--kind", "ros1", "--out", str(out), "--topic", "/nope=/imu"]
    _fails(args, "not in the bag: ['/nope']", out)


def test_unknown_schema_topic_in_map(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("ros1"), tmp_path / "out"
    args = ["ingest", str(bag), "--kind", "ros1", "--out", str(out), "--topic", "/imu/data=/imuu"]
    _fails(args, "unknown schema topics ['/imuu']", out)


def test_topic_of_wrong_type(make_bag: BagFactory, tmp_path: Path) -> None:
    bag, out = make_bag("ros1"), tmp_path / "out"
    args = ["ingest", str(bag), "--kind", "ros1", "--out", str(out), "--topic", "/odom=/imu"]
    _fails(args, "cannot fill imu", out)


def test_missing_file(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _fails(
        ["ingest", str(tmp_path / "x.ulg"), "--kind", "ulog", "--out", str(out)], "not found", out
    )


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_corrupted_bag_fails_cleanly(
    make_bag: BagFactory, tmp_path: Path, data: st.DataObject, corrupt_ingest: Callable[..., None]
) -> None:
    bag = tmp_path / "synthetic.bag"
    if not bag.exists():
        make_bag("ros1")
    corrupt_ingest(bag, "ros1", data, tmp_path)


def test_a_stamp_beyond_the_range_drops_that_message_or_strict_refuses_the_bag(
    make_bag: BagFactory, tmp_path: Path
) -> None:
    """Found by the fuzz test above (CI, 2026-12-21): byte 7688 set to 128 turns one IMU
    header stamp into ~2**31 s. Kept what validates: that one sample is dropped and counted
    in the IMU's quality report; strict: the error names the bag, not the output folder."""
    from impc.errors import LogError
    from impc.io.reader import read_metadata
    from impc.stages.ingest import ingest_file

    good = make_bag("ros1")
    raw = bytearray(good.read_bytes())
    raw[7688] = 128
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(raw))
    with pytest.raises(LogError) as err:
        ingest_file(bad, "ros1", tmp_path / "strict", strict=True)
    assert str(err.value) == (f"{bad}: topic /imu: 1 stamps outside [0, 2**31 s) (strict: true)")
    assert not (tmp_path / "strict").exists()
    ingest_file(good, "ros1", tmp_path / "good")
    ingest_file(bad, "ros1", tmp_path / "kept")
    n_good = read_flight(tmp_path / "good").imu.t_ns.shape[0]
    kept = read_flight(tmp_path / "kept")
    assert kept.imu.t_ns.shape[0] == n_good - 1
    assert int(kept.imu.t_ns.max()) < 2**31 * 10**9
    report = read_metadata(tmp_path / "kept").raw["quality"]["/imu"]
    assert report["stamps_out_of_range_dropped"] == 1
    assert report["count"] == n_good - 1


def test_inspect_bad_file(tmp_path: Path) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"hello world, not a log")
    res = runner.invoke(app, ["inspect", str(junk)])
    assert res.exit_code == 1
    assert (
        res.stderr.strip()
        == f"error: {junk}: unrecognised log format (not ULog, ROS 1 bag, MCAP or .db3)"
    )


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_inspect_bag(make_bag: BagFactory, kind: str) -> None:
    res = runner.invoke(app, ["inspect", str(make_bag(kind))], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "/imu/data" in res.stdout
    assert "40" in res.stdout
    assert "200.0" in res.stdout
