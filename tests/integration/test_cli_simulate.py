"""`impc-pipeline simulate` on the built-in default: metrics printed, PNG written."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from impc.cli import app


def test_simulate_default_prints_metrics_and_writes_png(tmp_path: Path) -> None:
    png = tmp_path / "sim.png"
    res = CliRunner().invoke(app, ["simulate", "--figure", str(png)])
    assert res.exit_code == 0, res.output
    assert "ST (s)" in res.output
    assert "tilt_20" in res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_bad_controller_is_one_line(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["simulate", "--controller", "lqr"])
    assert res.exit_code == 1
    assert res.output.strip() == "error: --controller must be pd or mpc, got 'lqr'"


def test_simulate_missing_scenario_names_the_file(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["simulate", "--scenario", str(tmp_path / "nope.yaml")])
    assert res.exit_code == 1
    assert "nope.yaml: scenario file not found" in res.output
