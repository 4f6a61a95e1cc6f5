"""The never-worse gate of the twin's denoiser, and the twin stage on the SITL sample log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from impc.ingest.convert import ingest_source
from impc.ingest.sources import QualityConfig, SourceConfig
from impc.io.writer import write_flight
from impc.reallog.twin.denoiser import denoiser_gate
from impc.sim.vehicle_file import load_vehicle
from impc.stages import train_real, train_twin

REPO = Path(__file__).resolve().parents[3]
SITL = "px4_sitl_mission_groundtruth"


def _report(tmp: Path, name: str, doc: dict[str, Any]) -> Path:
    d = tmp / "effectiveness"
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.json").write_text(json.dumps(doc), encoding="utf-8")
    return d


def _att(before: float, after: float) -> dict[str, Any]:
    return {"heldout_rmse_rad": {"before": before, "after": after}, "heldout_s": 1.7,
            "heldout_samples": 382}  # fmt: skip


def test_a_better_denoiser_is_taken_with_its_numbers(tmp_path: Path) -> None:
    d = _report(tmp_path, "x", {"attitude": _att(1.0e-3, 0.9e-3),
                                "replay": {"attitude": _att(1.0e-3, 0.8e-3)}})  # fmt: skip
    gate = denoiser_gate(d, "x")
    assert gate["denoiser"] == str(d / "x.replay.safetensors")  # the lower after of the two
    assert [c["better"] for c in gate["candidates"]] == [True, True]
    assert "0.001 -> 0.0008 rad" in gate["why"]


def test_a_worse_denoiser_leaves_the_classic_imu(tmp_path: Path) -> None:
    """Today's SITL numbers: classic 0.758e-3 rad, denoiser 0.851e-3 rad."""
    d = _report(tmp_path, "x", {"attitude": _att(0.758e-3, 0.851e-3),
                                "replay": {"attitude": _att(0.758e-3, 7.77e-3)}})  # fmt: skip
    gate = denoiser_gate(d, "x")
    assert gate["denoiser"] == "classic"
    assert "worse (best, attitude: 0.000758 -> 0.000851 rad)" in gate["why"]
    assert gate["candidates"][0]["heldout_rmse_rad"] == {"before": 0.758e-3, "after": 0.851e-3}


def test_equal_is_not_better(tmp_path: Path) -> None:
    d = _report(tmp_path, "x", {"attitude": _att(1e-3, 1e-3)})
    assert denoiser_gate(d, "x")["denoiser"] == "classic"


def test_without_ground_truth_or_report_the_imu_is_classic(tmp_path: Path) -> None:
    d = _report(tmp_path, "x", {"replay": {"final_loss": 1.0}})
    gate = denoiser_gate(d, "x")
    assert gate["denoiser"] == "classic"
    assert gate["why"].startswith("a replay denoiser was trained, but the log has no ground")
    none = denoiser_gate(d, "y")
    assert none["denoiser"] == "classic"
    assert "train_real wrote no report for this source" in none["why"]


def test_the_stage_reads_train_reals_folder() -> None:
    assert train_twin.DENOISER_DIR == train_real.OUT_NAME


@pytest.fixture(scope="module")
def sitl_twin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The twin stage on the ingested SITL sample log, beside a train_real report."""
    tmp = tmp_path_factory.mktemp("twin_sitl")
    src = SourceConfig(name=SITL, file=Path(f"datasets/samples/{SITL}.ulg"), kind="ulog",
                       segment={"select": "in_air"})  # fmt: skip
    data = tmp / "real" / SITL
    write_flight(data, ingest_source(src, REPO / src.file, QualityConfig()))
    _report(tmp / "models", SITL, {"attitude": _att(0.758e-3, 0.851e-3)})
    cfg, paths = train_twin.load_config(REPO / "pipeline" / "params.yaml",
                                        ["fit.bootstrap.replicates=2"])  # fmt: skip
    paths = paths.model_copy(update={"models_dir": tmp / "models"})
    return train_twin.run(cfg, paths, data, REPO)


def test_the_sitl_twin_records_its_imu_and_denoiser(sitl_twin: Path) -> None:
    report = json.loads((sitl_twin / "twin.json").read_text(encoding="utf-8"))
    imu = report["imu"]
    assert imu["source"] == "Allan deviation of the pre-arm stationary segment"
    t0, t1 = imu["segment_s"]
    assert 0.9 < t0 < 1.1  # vehicle_status: disarmed from 1.0 s
    assert 44.0 < t1 < 45.0  # armed at 45.0 s
    q = imu["quantities"]
    for ax in "xyz":  # Gazebo's simulated MEMS gyro: ~0.3-0.5 mrad/s/√Hz = 1-2 deg/√h
        assert 1.0 < q[f"gyro_arw_{ax}"]["value"] < 3.0
        assert q[f"gyro_arw_{ax}"]["ci"][0] < q[f"gyro_arw_{ax}"]["value"]
        assert abs(q[f"gyro_bias_{ax}"]["value"]) < 2e-3  # SITL: no turn-on bias to speak of
    assert abs(q["accel_bias_along_gravity"]["value"]) < 0.02
    vf = load_vehicle(sitl_twin / "vehicle.yaml")
    assert vf.imu.gyro_arw_deg_sqrt_h == max(q[f"gyro_arw_{ax}"]["value"] for ax in "xyz")
    assert vf.imu.model_dump() == imu["vehicle_file"]
    assert report["denoiser"]["denoiser"] == "classic"
    assert "denoiser" in [n["quantity"] for n in report["not_identified"]]
    assert not any(n["quantity"].startswith("imu") for n in report["not_identified"])
