"""The whole pipeline under DVC on the smoke parameters: runs, skips, reruns only what changed.

A scratch copy of the working tree (code, pipeline/, the sample logs, dvc.yaml) gets
`dvc init --no-scm` and `pipeline/params-smoke.yaml` as its params file. The bare-clone
check of the committed tree is `test_bare_clone.py`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def _dvc(repo: Path, *args: str) -> str:
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PYTHONPATH": str(repo), "MPLBACKEND": "Agg"}
    res = subprocess.run(["dvc", *args], cwd=repo, env=env, capture_output=True, text=True,
                         timeout=1500)  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout + res.stderr


def scratch_repo(tmp: Path) -> Path:
    repo = tmp / "repo"
    repo.mkdir()
    shutil.copytree(ROOT / "impc", repo / "impc", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "pipeline", repo / "pipeline")
    shutil.copy(ROOT / "dvc.yaml", repo / "dvc.yaml")
    shutil.copy(ROOT / ".dvcignore", repo / ".dvcignore")
    shutil.copytree(ROOT / "datasets" / "samples", repo / "datasets" / "samples")
    shutil.copy(ROOT / "pipeline" / "params-smoke.yaml", repo / "pipeline" / "params.yaml")
    _dvc(repo, "init", "--no-scm", "-q", "--force")
    return repo


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> Path:
    repo = scratch_repo(tmp_path_factory.mktemp("dvc"))
    _dvc(repo, "repro")
    return repo


def flown_cells(metrics: dict[str, dict[str, object]], *variants: str) -> int:
    """Cells of metrics.json in which every one of ``variants`` kept a flight (has a mean)."""
    cells = [k for k in metrics[variants[0]] if not k.startswith("breaking_speed_")]
    return sum(
        all(metrics[v].get(c, {}).get("imu_rmse_rad_mean") is not None for v in variants)  # type: ignore[attr-defined]
        for c in cells
    )


def test_smoke_pipeline_produces_the_report(smoke: Path) -> None:
    reports = smoke / "datasets" / "reports"
    for name in ("report.md", "metrics.json", "table1_initial.md", "table2_wind.csv",
                 "breaking_speeds.md", "fig3_pitch_wind.png", "estimators.md"):  # fmt: skip
        assert (reports / name).is_file(), name
    metrics = json.loads((reports / "metrics.json").read_text())
    assert set(metrics) >= {"imu_mpc", "imu_plus_mpc", "imu_mpc_plus", "impc", "ppo"}
    assert metrics["imu_mpc"]["initial_20"]["flights"] == 2
    verdict = metrics["attitude_estimation_learned_vs_classic_and_filters"]
    assert set(verdict) == {"imu_plus_mpc", "impc", "imu_plus_start_mpc", "imu_start_mpc"}
    assert verdict["impc"]["cells"] == flown_cells(metrics, "imu_mpc", "impc")
    for row in ("imu_start_mpc", "imu_plus_start_mpc"):  # the start bias: well below classic
        assert verdict[row]["attitude_cells_of_classic"]["initial 20"] < 0.8, verdict[row]
    assert set(verdict["imu_plus_start_mpc"]["attitude_cells_of_start"]) == {"initial 20"}
    for variant in ("imu_plus", "imu_plus_start", "mpc_plus", "impc", "ppo"):
        assert (smoke / "datasets" / "models" / variant).is_dir()


def test_nothing_changed_skips_every_stage(smoke: Path) -> None:
    out = _dvc(smoke, "repro")
    assert "Running stage" not in out
    assert "didn't change, skipping" in out


def test_one_param_reruns_only_its_dependents(smoke: Path) -> None:
    params = smoke / "pipeline" / "params.yaml"
    data = yaml.safe_load(params.read_text())
    data["eval"]["seeds_per_cell"] = 1
    params.write_text(yaml.safe_dump(data, sort_keys=False))
    status = _dvc(smoke, "status")
    assert "eval:" in status
    for stage in ("generate:", "train@mpc_plus:", "train_ppo:"):
        assert stage not in status
    out = _dvc(smoke, "repro")
    assert "Running stage 'eval'" in out
    assert "Running stage 'generate'" not in out
    assert "Running stage 'train@impc'" not in out
    data["generate"]["seed"] += 1  # a generate param: generate changes (and, once rerun,
    params.write_text(yaml.safe_dump(data, sort_keys=False))  # its data changes train's deps)
    status = _dvc(smoke, "status")
    assert "generate:" in status
    assert "train_ppo:" not in status  # PPO learns on the simulator, not from the logs
