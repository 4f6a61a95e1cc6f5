"""Stage ``train_rounds`` (``train-rounds``): outputs, the belief each round flies, resume,
same bytes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import polars as pl
import pytest
from typer.testing import CliRunner

from impc.cli import app
from impc.dynamics.vehicle import VehicleParams
from impc.stages import train_rounds as stage

PARAMS = """paths:
  scenarios_dir: {root}/scenarios
  models_dir: {root}/{models}
generate:
  noise: {{control_noise_std: 1.0e-4, attitude_noise_std_rad_s2: 8.73e-2, imu_unit_seed: 0}}
train_rounds:
  rounds: {{rounds: 3, iterations_per_round: 1, scenarios: [short_tilt], seed: 5}}
  trainer: {{variant: mpc_plus, objective: bilevel, bilevel_gradient: first_order,
    lr_params: 0.05, mpc_horizon: 10}}
"""
OUTPUTS = ("weights.safetensors", "learned_params.json", "rounds.csv", "curves.csv")


def _params(root: Path, models: str) -> Path:
    (root / "scenarios").mkdir(exist_ok=True)
    (root / "scenarios" / "short_tilt.yaml").write_text(
        "name: short_tilt\nduration_s: 0.6\ninitial_euler_deg: [15, -15, 10]\n"
    )
    p = root / f"{models}.yaml"
    p.write_text(PARAMS.format(root=root, models=models))
    return p


def _digest(folder: Path) -> dict[str, str]:
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in OUTPUTS}


@pytest.fixture(scope="module")
def first(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rounds")
    res = CliRunner().invoke(app, ["train-rounds", "--params", str(_params(root, "a"))])
    assert res.exit_code == 0, res.output
    return root / "a" / "rounds_mpc_plus"


def test_outputs_and_rounds_table(first: Path) -> None:
    for name in (*OUTPUTS, "config.json", "curves.png"):
        assert (first / name).is_file()
    rounds = pl.read_csv(first / "rounds.csv")
    truth = VehicleParams()
    assert rounds["round"].to_list() == [0, 1, 2]
    assert rounds["mass_kg"][0] == pytest.approx(1.5 * truth.mass_kg)  # round 0: initial guess
    assert rounds["mass_kg"][1] != rounds["mass_kg"][0]  # round 1 flies the learned belief
    info = json.loads((first / "learned_params.json").read_text())
    assert info["objective"] == "bilevel"
    assert info["rounds"] == 3
    assert info["iterations"] == 3


def test_interrupted_run_resumes_to_the_same_bytes(first: Path, tmp_path: Path) -> None:
    cfg, noise, paths = stage.load_config(_params(tmp_path, "b"))

    def stop_after_first(done: int, total: int, row: dict[str, float]) -> None:
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stage.run(cfg, noise, paths, stop_after_first)
    assert not (tmp_path / "b" / "rounds_mpc_plus").exists()  # nothing half-written
    assert (tmp_path / "b" / ".checkpoints" / "rounds_mpc_plus.pt").is_file()
    out = stage.run(cfg, noise, paths)
    assert _digest(out) == _digest(first)
    assert not (tmp_path / "b" / ".checkpoints").exists()


def test_unknown_key_is_a_one_line_error(tmp_path: Path) -> None:
    params = _params(tmp_path, "c")
    res = CliRunner().invoke(
        app, ["train-rounds", "--params", str(params), "--set", "rounds.round=2"]
    )
    assert res.exit_code != 0
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1
    assert "round" in errors[0]
