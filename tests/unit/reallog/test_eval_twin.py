"""``impc-pipeline eval-twin``: both rows flown on a twin, the same bytes twice, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from impc.cli import app
from impc.reallog.px4_tracking import attitude_tracking
from tests.unit.reallog.conftest import write_vehicle_file

REPO = Path(__file__).parents[3]


def _setup(tmp: Path) -> tuple[Path, Path]:
    twin = tmp / "models" / "twin" / "small_quad"
    twin.mkdir(parents=True)
    write_vehicle_file(twin / "vehicle.yaml")  # 0.6 kg, 0.3x the Iris inertia, lag and delay
    gate = {"denoiser": {"denoiser": "classic", "why": "every denoiser makes it worse"}}
    (twin / "twin.json").write_text(json.dumps(gate), encoding="utf-8")
    scenarios = tmp / "scenarios"
    scenarios.mkdir()
    sc = yaml.safe_load((REPO / "pipeline" / "scenarios" / "tilt_20.yaml").read_text())
    sc["duration_s"] = 1.5
    (scenarios / "tilt_20.yaml").write_text(yaml.safe_dump(sc), encoding="utf-8")
    params = tmp / "params.yaml"
    doc = {
        "paths": {"scenarios_dir": str(scenarios), "real_dir": str(tmp / "real"),
                  "twin_dir": str(tmp / "twin")},
        "eval_twin": {"seed": 4242, "seeds_per_cell": 2,
                      "nominal_file": str(REPO / "pipeline" / "vehicles" / "iris.yaml"),
                      "initial_cells": ["tilt_20"], "impulse_cells": [], "step_cells": []},
    }  # fmt: skip
    params.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return twin, params


def gate_of(twin: Path) -> object:
    return json.loads((twin / "twin.json").read_text())["denoiser"]


def test_both_rows_fly_on_the_twin_and_repeat_their_bytes(tmp_path: Path) -> None:
    twin, params = _setup(tmp_path)
    args = ["eval-twin", "--twin", str(twin), "--params", str(params)]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    out = tmp_path / "twin" / "small_quad"
    metrics = json.loads((out / "metrics.json").read_text())
    rows = {r["controller"]: r for r in metrics["rows"]}
    assert set(rows) == {"IMU+MPC (nominal)", "IMU+MPC⁺ (twin)"}
    assert all(r["lost"] == "0/2" for r in rows.values())
    # the MPC believing the Iris (2.5x the mass, 3.3x the inertia) flies the small quad
    # otherwise than the one believing it
    assert rows["IMU+MPC (nominal)"]["RMSE (°)"] != rows["IMU+MPC⁺ (twin)"]["RMSE (°)"]
    assert "not_measured" in metrics["log_attitude_tracking"]  # no ingested flight here
    report = (out / "report.md").read_text()
    assert "motor lag 15.0 ms, control delay 8.0 ms" in report
    assert metrics["denoiser_gate"] == gate_of(twin)
    assert "kept the classic IMU (every denoiser makes it worse), so iMPC" in report
    assert "](twin_metrics.png)" in report
    assert "](twin_attitude_20deg.png)" in report  # the tilt_20 cell is flown here
    written = {f: (out / f).read_bytes() for f in
               ("flights.csv", "twin_metrics.png", "twin_attitude_20deg.png")}  # fmt: skip
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    assert {f: (out / f).read_bytes() for f in written} == written


def test_a_folder_without_a_twin_is_a_one_line_error(tmp_path: Path) -> None:
    _, params = _setup(tmp_path)
    res = CliRunner().invoke(app, ["eval-twin", "--twin", str(tmp_path), "--params", str(params)])
    assert res.exit_code == 1
    assert res.output.strip().splitlines() == [
        f"error: {tmp_path}: no vehicle.yaml (run `impc-pipeline train --variant twin`)"
    ]
    assert not (tmp_path / "twin").exists()


def test_the_logs_tracking_and_its_steps_stand_beside_the_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With a source log measured (the stabilized sample, steps of 2° and more)."""
    twin, params = _setup(tmp_path)
    log = REPO / "datasets" / "samples" / "px4_real_flight_stabilized.ulg"
    measured = attitude_tracking(log, step_min_deg=2.0).to_json()
    monkeypatch.setattr("impc.stages.eval_twin._log_tracking", lambda *_: measured)
    res = CliRunner().invoke(app, ["eval-twin", "--twin", str(twin), "--params", str(params)])
    assert res.exit_code == 0, res.output
    out = tmp_path / "twin" / "small_quad"
    tracking = json.loads((out / "metrics.json").read_text())["log_attitude_tracking"]
    assert tracking["steps_found"] == 2
    assert [round(s["t_s"], 1) for s in tracking["steps"]] == [24.9, 40.2]
    report = (out / "report.md").read_text()
    assert "rotation angle to the setpoint 1.259° RMS" in report
    assert "2 step(s), 2 settled, median 0.025 s, max 0.050 s" in report
    assert "at 24.9 s (2.5°: 0.000 s), 40.2 s (2.3°: 0.050 s)" in report
