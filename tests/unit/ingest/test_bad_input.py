"""Bad input: one-line error naming the file and the problem, exit code 1, no output."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from impc.cli import app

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
    bag, out = make_bag("ros1"), tmp_path / "out"
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    _fails(["ingest", str(cut), "--kind", "ros1", "--out", str(out)], "not a readable bag", out)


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
