"""Bad input: the writer refuses invalid flights; the reader gives one-line LogErrors."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from impc.errors import LogError
from impc.io import cdr, read_flight, read_flights, read_topics, write_flight
from impc.io import writer as writer_module
from impc.io.schema import (
    CUSTOM_DATA_KEY,
    FRAME_BODY,
    MCAP_FILE_NAME,
    MSG_IMU,
    ROSBAG2_METADATA_FILE,
    SCHEMA_VERSION,
    TOPIC_IMU,
    MsgKind,
)

MSG_TOPIC = TOPIC_IMU


def _one_line(err: pytest.ExceptionInfo[LogError], *needles: str) -> str:
    text = str(err.value)
    assert "\n" not in text
    for needle in needles:
        assert needle in text, text
    return text


@pytest.fixture
def flight_dir(tmp_path: Path, make_flight: Any) -> Path:
    out = tmp_path / "flight_7"
    write_flight(out, make_flight(n_imu=40))
    return out


# --- writer validation --------------------------------------------------------------------
def _break(flight: Any, case: str) -> str:
    if case == "duplicate":
        flight.imu.t_ns[5] = flight.imu.t_ns[4]
        return "/imu: timestamps duplicated at index 5"
    if case == "decreasing":
        flight.ground_truth.t_ns[3] -= 10**9
        return "/ground_truth: timestamps not increasing at index 3"
    if case == "nan":
        flight.control.torque_nm[2, 1] = np.nan
        return "/control: torque_nm contains NaN or inf"
    if case == "inf":
        flight.reference.quat_wxyz[0, 0] = np.inf
        return "/reference: quat_wxyz contains NaN or inf"
    if case == "shape":
        flight.estimate.omega_rad_s = flight.estimate.omega_rad_s[:, :2]
        return "/estimate: omega_rad_s has shape"
    if case == "float_times":
        flight.disturbance.t_ns = flight.disturbance.t_ns.astype(float)
        return "/disturbance: t_ns must be 1-D integers"
    if case == "negative_time":
        flight.imu.t_ns = flight.imu.t_ns - flight.imu.t_ns[1]
        return "/imu: t_ns outside"
    if case == "cov_shape":
        flight.imu.gyro_cov = np.zeros(3)
        return "/imu: gyro_cov has shape"
    if case == "no_imu_messages":
        flight.imu.t_ns = flight.imu.t_ns[:0]
        flight.imu.gyro_rad_s = flight.imu.gyro_rad_s[:0]
        flight.imu.accel_m_s2 = flight.imu.accel_m_s2[:0]
        return "/imu has no messages"
    flight.metadata["seed"] = np.int64(3)
    return "metadata is not plain YAML"


WRITER_CASES = ["duplicate", "decreasing", "nan", "inf", "shape", "float_times",
                "negative_time", "cov_shape", "no_imu_messages", "metadata"]  # fmt: skip


@pytest.mark.parametrize("case", WRITER_CASES)
def test_writer_rejects_invalid_flights(tmp_path: Path, make_flight: Any, case: str) -> None:
    flight = make_flight(n_imu=40)
    problem = _break(flight, case)
    out = tmp_path / "bad"
    with pytest.raises(LogError) as err:
        write_flight(out, flight)
    _one_line(err, str(out), problem)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


# --- reader -------------------------------------------------------------------------------
def test_truncated_mcap(flight_dir: Path) -> None:
    mcap = flight_dir / MCAP_FILE_NAME
    data = mcap.read_bytes()
    for cut in (len(data) - 3, len(data) // 2, 30):
        mcap.write_bytes(data[:cut])
        with pytest.raises(LogError) as err:
            read_flight(flight_dir)
        _one_line(err, str(mcap), "truncated")


def test_corrupted_mcap(flight_dir: Path) -> None:
    mcap = flight_dir / MCAP_FILE_NAME
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside the compressed chunk
    mcap.write_bytes(bytes(data))
    with pytest.raises(LogError) as err:
        read_topics(flight_dir)
    _one_line(err, str(mcap), "corrupt")


def test_not_an_mcap_at_all(flight_dir: Path) -> None:
    (flight_dir / MCAP_FILE_NAME).write_bytes(b"hello, this is not a flight" * 10)
    with pytest.raises(LogError) as err:
        read_flight(flight_dir / MCAP_FILE_NAME)
    _one_line(err, MCAP_FILE_NAME, "not an MCAP file")


def test_folder_without_metadata_yaml(flight_dir: Path) -> None:
    (flight_dir / ROSBAG2_METADATA_FILE).unlink()
    with pytest.raises(LogError) as err:
        read_flight(flight_dir)
    _one_line(err, str(flight_dir), "metadata.yaml missing")


@pytest.mark.parametrize("what", ["random_file", "missing_path", "foreign_bag", "not_yaml"])
def test_not_a_flight(tmp_path: Path, flight_dir: Path, what: str) -> None:
    meta = flight_dir / ROSBAG2_METADATA_FILE
    if what == "random_file":
        target = tmp_path / "notes.txt"
        target.write_text("x")
        needle = "not a flight"
    elif what == "missing_path":
        target, needle = tmp_path / "nowhere", "no such flight"
    elif what == "foreign_bag":
        doc = yaml.safe_load(meta.read_text())
        doc["rosbag2_bagfile_information"]["custom_data"] = None
        meta.write_text(yaml.safe_dump(doc))
        target, needle = flight_dir, "not an impc flight"
    else:
        meta.write_text("[: not yaml")
        target, needle = flight_dir, "not valid YAML"
    with pytest.raises(LogError) as err:
        read_flight(target)
    _one_line(err, target.name, needle)


def test_missing_required_topic(tmp_path: Path, make_flight: Any) -> None:
    flight = make_flight(n_imu=16)
    flight.ground_truth = None
    write_flight(tmp_path / "f", flight)
    read_flight(tmp_path / "f")  # /imu only is required by default
    with pytest.raises(LogError) as err:
        read_flight(tmp_path / "f", require=("/imu", "/ground_truth"))
    _one_line(err, MCAP_FILE_NAME, "required topic /ground_truth missing")
    with pytest.raises(LogError) as err:
        read_flights(tmp_path, require=("/ground_truth",))
    _one_line(err, "required topic /ground_truth missing")


def test_imu_missing_from_file(tmp_path: Path, flight_dir: Path) -> None:
    with pytest.raises(LogError) as err:
        read_topics(flight_dir, require=("/nope",))
    _one_line(err, "unknown required topic")


def _rosbags_bag(path: Path, t_ns: list[int]) -> Path:
    """A bag written by rosbags' own Writer and MCAP storage, /imu messages in given order."""
    ts = writer_module.typestore()
    bag = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
    bag.set_custom_data(CUSTOM_DATA_KEY, yaml.safe_dump({"schema_version": SCHEMA_VERSION}))
    with bag:
        conn = bag.add_connection(MSG_TOPIC, MSG_IMU, typestore=ts)
        blocks = np.zeros((len(t_ns), 37))
        raw = cdr.encode(MsgKind.IMU, np.asarray(t_ns), blocks, FRAME_BODY).tobytes()
        size = len(raw) // len(t_ns)
        for i, t in enumerate(t_ns):
            bag.write(conn, t, raw[i * size : (i + 1) * size])
    return path


def test_reads_bag_written_by_rosbags_itself(tmp_path: Path) -> None:
    frames = read_topics(_rosbags_bag(tmp_path / "rb", [10, 20, 30]))
    assert frames[MSG_TOPIC]["t_ns"].to_list() == [10, 20, 30]


BAD_TIMES = [
    ([10, 20, 20, 30], "duplicated at index 2"),
    ([10, 30, 20, 40], "not increasing at index 2"),
]


@pytest.mark.parametrize(("times", "problem"), BAD_TIMES)
def test_non_monotonic_timestamps_in_file(tmp_path: Path, times: list[int], problem: str) -> None:
    bag = _rosbags_bag(tmp_path / "rb", times)
    with pytest.raises(LogError) as err:
        read_flight(bag)
    _one_line(err, ".mcap", "/imu", problem)


def test_schema_version_from_the_future(flight_dir: Path) -> None:
    meta = flight_dir / ROSBAG2_METADATA_FILE
    doc = yaml.safe_load(meta.read_text())
    custom = doc["rosbag2_bagfile_information"]["custom_data"]
    inner = yaml.safe_load(custom[CUSTOM_DATA_KEY])
    inner["schema_version"] = SCHEMA_VERSION + 1
    custom[CUSTOM_DATA_KEY] = yaml.safe_dump(inner)
    meta.write_text(yaml.safe_dump(doc))
    with pytest.raises(LogError) as err:
        read_flight(flight_dir)
    _one_line(err, ROSBAG2_METADATA_FILE, f"schema version {SCHEMA_VERSION + 1} is newer")


def test_empty_folder_of_flights(tmp_path: Path) -> None:
    with pytest.raises(LogError) as err:
        read_flights(tmp_path)
    _one_line(err, str(tmp_path), "no flights")


# --- atomicity ----------------------------------------------------------------------------
def test_interrupted_write_keeps_previous_output(
    tmp_path: Path, make_flight: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "flight"
    write_flight(out, make_flight(n_imu=40, seed=1))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = {"n": 0}
    real = writer_module._McapStorage.write

    def failing(self: Any, *args: Any) -> None:
        calls["n"] += 1
        if calls["n"] == 50:
            raise KeyboardInterrupt
        real(self, *args)

    monkeypatch.setattr(writer_module._McapStorage, "write", failing)
    with pytest.raises(KeyboardInterrupt):
        write_flight(out, make_flight(n_imu=40, seed=2))
    assert calls["n"] == 50
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["flight"]
    shutil.rmtree(out)
    monkeypatch.undo()
    write_flight(out, make_flight(n_imu=40, seed=2))
    assert read_flight(out).metadata["seed"] == 2
