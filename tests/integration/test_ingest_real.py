"""The four public real logs ingest; counts, rates and end samples match pyulog / rosbags."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyulog import ULog
from rosbags.highlevel import AnyReader
from typer.testing import CliRunner

from impc.cli import app
from impc.config import load_section
from impc.errors import LogError
from impc.ingest.frames import vec_frd_to_flu
from impc.io.reader import read_flight
from impc.stages.ingest import IngestConfig, ingest_file, load_sources, run
from impc.stages.sections import Paths

REPO = Path(__file__).resolve().parents[2]
REAL = REPO / "datasets" / "samples"
ULOGS = ["px4_real_flight_stabilized", "px4_sitl_mission_groundtruth", "px4_handheld_tilt"]


@pytest.fixture(scope="module")
def ingested(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Run the stage on the repo's sources.yaml into a temporary real_dir."""
    out = tmp_path_factory.mktemp("real")
    paths = Paths(sources_file=Path("pipeline/sources.yaml"), real_dir=out)
    written = run(IngestConfig(), paths, REPO)
    assert [p.name for p in written] == [*ULOGS, "ros1_husky_imu"]
    return out


@pytest.mark.parametrize("name", ULOGS)
def test_ulog_imu_matches_pyulog(ingested: Path, name: str) -> None:
    flight = read_flight(ingested / name)
    sc = ULog(str(REAL / f"{name}.ulg"), ["sensor_combined"]).get_dataset("sensor_combined").data
    t = sc["timestamp"].astype(np.int64) * 1000
    seg = flight.metadata["ingest"]["segment"]
    sel = (t >= flight.imu.t_ns[0]) & (t <= flight.imu.t_ns[-1])
    assert len(flight.imu.t_ns) == int(sel.sum())
    if seg["select"] == "all":
        assert len(flight.imu.t_ns) == len(t)  # every sample kept
    np.testing.assert_array_equal(flight.imu.t_ns, t[sel])
    gyro = np.stack([sc[f"gyro_rad[{i}]"] for i in range(3)], 1)[sel]
    accel = np.stack([sc[f"accelerometer_m_s2[{i}]"] for i in range(3)], 1)[sel]
    for k in (0, -1):  # first and last sample equal the source after FRD -> FLU
        np.testing.assert_array_equal(flight.imu.gyro_rad_s[k], vec_frd_to_flu(gyro[k]))
        np.testing.assert_array_equal(flight.imu.accel_m_s2[k], vec_frd_to_flu(accel[k]))
    rate = 1e9 / np.median(np.diff(t[sel]))
    assert flight.metadata["quality"]["/imu"]["rate_hz"] == pytest.approx(rate, abs=1e-3)


def test_segments_and_ground_truth(ingested: Path) -> None:
    real = read_flight(ingested / "px4_real_flight_stabilized")
    seg = real.metadata["ingest"]["segment"]
    assert seg["select"] == "in_air"
    assert 84.0 < seg["to_s"] - seg["from_s"] < 87.0
    assert real.ground_truth is None
    assert real.metadata["has_ground_truth"] is False
    assert real.control is not None
    assert real.metadata["source_notes"]["control_thrust_scale_n"] == "unknown"
    assert real.control.force_n[:, 2].mean() > 0.3  # hover thrust: up (+z FLU), normalised
    assert real.metadata["context"]["flight_modes"][0]["name"] == "STAB"
    sitl = read_flight(ingested / "px4_sitl_mission_groundtruth")
    seg = sitl.metadata["ingest"]["segment"]
    assert 8.0 < seg["to_s"] - seg["from_s"] < 9.5  # 8.7 s airborne
    assert sitl.ground_truth is not None
    assert sitl.metadata["has_ground_truth"] is True
    assert sitl.estimate is not None
    assert sitl.estimate.position_m[:, 2].max() > 2.0  # climbs ~2.5 m: ENU z up
    # Hovering accelerometer reads +g along FLU z.
    assert 9.0 < np.median(sitl.imu.accel_m_s2[:, 2]) < 10.6
    hand = read_flight(ingested / "px4_handheld_tilt")
    assert hand.ground_truth is None
    assert "/ground_truth" in hand.metadata["topics_missing"]
    assert hand.metadata["ingest"]["segment"]["armed_intervals_s"] == []


def test_ros1_bag_matches_rosbags(ingested: Path) -> None:
    flight = read_flight(ingested / "ros1_husky_imu")
    with AnyReader([REAL / "ros1_husky_imu.bag"]) as r:
        conn = [c for c in r.connections if c.topic == "/imu/data"]
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conn)]
        count = conn[0].msgcount
    assert len(flight.imu.t_ns) == count == 11865
    for k in (0, -1):
        m = msgs[k]
        assert flight.imu.t_ns[k] == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        av, la = m.angular_velocity, m.linear_acceleration
        np.testing.assert_array_equal(flight.imu.gyro_rad_s[k], [av.x, av.y, av.z])
        np.testing.assert_array_equal(flight.imu.accel_m_s2[k], [la.x, la.y, la.z])
    assert flight.metadata["quality"]["/imu"]["rate_hz"] == pytest.approx(30.0, abs=0.5)
    assert flight.metadata["has_ground_truth"] is False
    assert flight.estimate is not None


def test_reingest_is_byte_identical(ingested: Path, tmp_path: Path) -> None:
    src = REAL / "px4_handheld_tilt.ulg"
    ingest_file(src, "ulog", tmp_path / "a" / "hand")
    ingest_file(src, "ulog", tmp_path / "b" / "hand")
    for f in ("metadata.yaml", "flight.mcap"):
        assert (tmp_path / "a" / "hand" / f).read_bytes() == (
            tmp_path / "b" / "hand" / f
        ).read_bytes()


def test_config_loads(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(
        "paths: {sources_file: pipeline/sources.yaml, real_dir: datasets/real, other: x}\n"
        "ingest: {only: [], quality: {gap_factor: 2.5}}\n"
    )
    cfg = load_section(IngestConfig, params, "ingest", ["quality.gap_factor=3"])
    assert cfg.quality.gap_factor == 3.0
    assert len(load_sources(REPO / "pipeline/sources.yaml").sources) == 4


def test_truncated_ulog_cli(tmp_path: Path) -> None:
    """A cut-off ULog: by default the sound part is ingested and the cut is reported to the
    byte; ``strict`` refuses with the one-line error the old policy gave."""
    raw = (REAL / "px4_sitl_mission_groundtruth.ulg").read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(raw[: len(raw) // 2 + 7])
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["ingest", str(cut), "--kind", "ulog", "--out", str(out)])
    assert res.exit_code == 0, res.output
    damage = read_flight(out).metadata["quality"]["source_damage"]
    (tail,) = damage["dropped"]
    assert tail["kind"] == "truncated_tail"
    assert tail["first_offset"] + tail["bytes"] == len(raw) // 2 + 7  # up to the cut
    assert 0 < tail["bytes"] < 65536 + 3  # one partial message at most
    strict_out = tmp_path / "s"
    with pytest.raises(LogError) as err:
        ingest_file(cut, "ulog", strict_out, strict=True)
    assert str(err.value) == f"{cut}: truncated ULog: the last message is cut off"
    assert not strict_out.exists()
    res = CliRunner().invoke(
        app, ["ingest", str(cut), "--kind", "ulog", "--out", str(strict_out), "--strict"]
    )
    assert res.exit_code == 1
    assert res.output.strip().splitlines()[-1] == f"error: {err.value}"
    assert not strict_out.exists()


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_corrupted_ulog_fails_cleanly(
    tmp_path: Path, data: st.DataObject, corrupt_ingest: Callable[..., None]
) -> None:
    corrupt_ingest(REAL / "px4_sitl_mission_groundtruth.ulg", "ulog", data, tmp_path)
