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


def test_eval_without_a_trained_model_is_a_one_line_error(tmp_path: Path) -> None:
    import shutil

    root = Path(__file__).resolve().parents[2]
    shutil.copytree(root / "pipeline", tmp_path / "pipeline")
    params = tmp_path / "pipeline" / "params.yaml"
    text = params.read_text().replace("models_dir: datasets/models", f"models_dir: {tmp_path}/none")
    text = text.replace(
        "scenarios_dir: pipeline/scenarios", f"scenarios_dir: {tmp_path}/pipeline/scenarios"
    )
    params.write_text(text)
    res = CliRunner().invoke(app, ["eval", "--params", str(params), "--set", "variants=[impc]"])
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    assert "no trained model for variant impc" in lines[0]
    bad = tmp_path / "pipeline" / "scenarios" / "tilt_10.yaml"
    bad.write_text(bad.read_text() + "gusty: true\n")
    res = CliRunner().invoke(app, ["eval", "--params", str(params)])
    assert res.exit_code == 1
    assert "tilt_10.yaml: unknown scenario key 'gusty'" in res.output
