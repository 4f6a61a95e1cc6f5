"""Stage ``train`` on a tiny data set: outputs, deterministic bytes, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from impc.cli import app
from impc.control.pd import PDAttitudeController
from impc.dynamics.vehicle import VehicleParams
from impc.io.flight import FlightLog
from impc.io.writer import write_flight
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import load_scenarios
from impc.sim.simulator import fly

SCENARIOS = Path(__file__).parents[2] / "pipeline" / "scenarios"
PARAMS = """paths:
  sim_dir: {root}/sim
  models_dir: {root}/models
train:
  trainer:
    iterations: 6
    checkpoint_every: 2
    denoiser: {{window: 4, encoder_width: 8, decoder_width: 8}}
"""


def _logs() -> list[FlightLog]:
    truth = VehicleParams()
    scs = load_scenarios(SCENARIOS, ["tilt_10", "tilt_20"])
    specs = [FlightSpec(sc.model_copy(update={"duration_s": 0.5}), 3 + i) for i, sc in
             enumerate(scs)]  # fmt: skip
    res = fly(specs, PDAttitudeController(truth), truth, SimConfig())
    meta = {"vehicle": {"mass_kg": truth.mass_kg, "inertia_kgm2": truth.inertia_kgm2}}
    return [flight_log(res, i, meta) for i in range(2)]


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    r = tmp_path_factory.mktemp("train")
    for i, log in enumerate(_logs()):
        write_flight(r / "sim" / "train" / f"f{i}", log)
    (r / "params.yaml").write_text(PARAMS.format(root=r))
    return r


def _run(root: Path, *args: str) -> tuple[int, str]:
    """Exit code and, on failure, the ``error:`` lines (else the whole output)."""
    res = CliRunner().invoke(app, ["train", "--params", str(root / "params.yaml"), *args])
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    return res.exit_code, "\n".join(errors) if res.exit_code else res.output


@pytest.mark.parametrize("variant", ["mpc_plus", "imu_plus", "imu_plus_start", "impc"])
def test_outputs_and_deterministic_bytes(root: Path, variant: str) -> None:
    code, out = _run(root, "--variant", variant)
    assert code == 0, out
    d = root / "models" / variant
    names = {"weights.safetensors", "learned_params.json", "config.json", "curves.csv",
             "curves.png", "checkpoint.pt"}  # fmt: skip
    assert names <= {p.name for p in d.iterdir()}
    first = {n: (d / n).read_bytes() for n in ("weights.safetensors", "learned_params.json",
                                               "curves.csv", "curves.png")}  # fmt: skip
    info = json.loads(first["learned_params.json"])
    assert info["variant"] == variant
    assert info["iterations"] == 6
    assert info.get("start_bias_samples") == (4 if variant == "imu_plus_start" else None)
    assert len(first["curves.csv"].decode().splitlines()) == 7
    code, _ = _run(root, "--variant", variant)
    assert code == 0
    assert all((d / n).read_bytes() == b for n, b in first.items())


def test_bad_inputs_are_one_line_errors(root: Path, tmp_path: Path) -> None:
    code, out = _run(root, "--set", f"data_dir={tmp_path}")
    assert code == 1
    assert "no flight logs" in out
    assert len(out.strip().splitlines()) == 1
    code, out = _run(root, "--variant", "nope")
    assert code == 1
    assert "--variant" in out
    log = _logs()[0]
    log.ground_truth = None
    write_flight(tmp_path / "nogt" / "f0", log)
    code, out = _run(root, "--variant", "imu_plus", "--set", f"data_dir={tmp_path / 'nogt'}")
    assert code == 1
    assert "ground_truth" in out
    assert len(out.strip().splitlines()) == 1
    log.control = None
    write_flight(tmp_path / "noctl" / "f0", log)
    code, out = _run(root, "--set", f"data_dir={tmp_path / 'noctl'}")
    assert code == 1
    assert "/control" in out, out
    code, out = _run(root, "--set", "trainer.lr_params=1e30")
    assert code == 1
    assert "non-finite loss" in out, out


ALL_OUTPUTS = ("weights.safetensors", "learned_params.json", "config.json", "curves.csv",
               "curves.png", "checkpoint.pt")  # fmt: skip


def _bytes(root: Path, variant: str) -> dict[str, bytes]:
    return {n: (root / "models" / variant / n).read_bytes() for n in ALL_OUTPUTS}


def test_impc_assembled_from_its_halves_is_the_joint_run_to_the_byte(root: Path) -> None:
    for half in ("mpc_plus", "imu_plus"):
        assert _run(root, "--variant", half)[0] == 0
    code, out = _run(root, "--variant", "impc")
    assert code == 0, out
    assert "assembled from mpc_plus and imu_plus" in out
    assembled = _bytes(root, "impc")
    code, out = _run(root, "--variant", "impc", "--joint")
    assert code == 0, out
    assert "assembled" not in out
    assert _bytes(root, "impc") == assembled  # every file, the checkpoint's pickle included


def test_impc_trains_jointly_where_its_halves_do_not_match(root: Path) -> None:
    assert _run(root, "--variant", "impc", "--joint")[0] == 0
    joint = _bytes(root, "impc")
    assert _run(root, "--variant", "mpc_plus")[0] == 0
    assert _run(root, "--variant", "imu_plus", "--set", "trainer.lr_network=0.01")[0] == 0
    code, out = _run(root, "--variant", "impc")  # imu_plus now has another config
    assert code == 0, out
    assert "trained jointly (imu_plus in" in out
    assert "another config or data" in out
    assert _bytes(root, "impc") == joint
    code, out = _run(root, "--variant", "impc", "--set", "trainer.consistency_weight=0.1")
    assert code == 0, out
    assert "trained jointly (consistency_weight > 0" in out
    assert _bytes(root, "impc")["weights.safetensors"] != joint["weights.safetensors"]
