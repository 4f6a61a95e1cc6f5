"""The README's main command on a bare clone: no ``shared/`` beside it, nothing installed anew.

``git clone`` of the committed tree into a temporary folder that holds nothing else, the
smoke params copied over ``pipeline/params.yaml`` (as the README says), then ``dvc repro``:
every stage runs (ingest reads the sample logs tracked in ``datasets/samples/``), the report
is written with its tables and verdicts, and a second ``dvc repro`` runs no stage. A second
bare clone, run from scratch, gives every stage's output the same hash (same params and
seed, same bytes). Last, one changed param reruns only the stages that depend on it. It
checks what is committed (HEAD), so commit before running it locally. (These are the only
tests that run the whole graph: one smoke ``dvc repro`` takes minutes, so they are slow.)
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
pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, timeout_s: float = 1800) -> str:
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PYTHONPATH": str(cwd), "MPLBACKEND": "Agg"}
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=timeout_s)  # fmt: skip
    assert res.returncode == 0, f"{' '.join(cmd)}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res.stdout + res.stderr


def _bare_clone(home: Path) -> Path:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.fail("the bare-clone check needs git and a git checkout of the project")
    repo = home / "impc-pipeline"
    _run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(repo)], home)
    assert sorted(p.name for p in home.iterdir()) == ["impc-pipeline"]  # no shared/ beside it
    shutil.copy(repo / "pipeline" / "params-smoke.yaml", repo / "pipeline" / "params.yaml")
    return repo


def _out_hashes(repo: Path) -> dict[str, list[str]]:
    lock = yaml.safe_load((repo / "dvc.lock").read_text(encoding="utf-8"))
    return {s: [o["md5"] for o in v.get("outs", [])] for s, v in lock["stages"].items()}


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _bare_clone(tmp_path_factory.mktemp("user"))


@pytest.fixture(scope="module")
def first_repro(clone: Path) -> str:
    """``dvc repro`` of the clone (its output); the tests below read what it wrote."""
    return _run(["dvc", "repro"], clone)


def test_readme_main_command_runs_on_a_bare_clone(clone: Path, first_repro: str) -> None:
    out = first_repro
    for stage in ("generate", "ingest", "train_impc", "train_real", "train_ppo", "eval",
                  "eval_rotorpy", "report_rotorpy"):  # fmt: skip
        assert f"Running stage '{stage}'" in out, stage
    assert "impc: assembled from mpc_plus and imu_plus" in out  # its halves were reused
    report = clone / "datasets" / "reports" / "report.md"
    assert report.is_file()
    assert "Table 1" in report.read_text(encoding="utf-8")
    for source in ("px4_real_flight_stabilized", "px4_sitl_mission_groundtruth",
                   "px4_handheld_tilt", "ros1_husky_imu"):  # fmt: skip
        assert (clone / "datasets" / "real" / source / "flight.mcap").is_file(), source
    again = _run(["dvc", "repro"], clone)
    assert "Running stage" not in again
    assert "didn't change, skipping" in again


def flown_cells(metrics: dict[str, dict[str, object]], *variants: str) -> int:
    """Cells of metrics.json in which every one of ``variants`` kept a flight (has a mean)."""
    cells = [k for k in metrics[variants[0]] if not k.startswith("breaking_speed_")]
    return sum(
        all(metrics[v].get(c, {}).get("imu_rmse_rad_mean") is not None for v in variants)  # type: ignore[attr-defined]
        for c in cells
    )


def test_the_smoke_report_holds_its_tables_and_the_estimator_verdict(
    clone: Path, first_repro: str
) -> None:
    reports = clone / "datasets" / "reports"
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
        assert (clone / "datasets" / "models" / variant).is_dir()


def test_a_second_bare_clone_gives_every_output_the_same_hash(
    clone: Path, first_repro: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """Two clean runs of the same commit, params and seeds: every stage's outputs hash the
    same (what the committed dvc.lock promises a user)."""
    assert "Running stage" in first_repro
    other = _bare_clone(tmp_path_factory.mktemp("user2"))
    _run(["dvc", "repro"], other)
    first, second = _out_hashes(clone), _out_hashes(other)
    assert len(first) >= 15
    assert first == second


def test_one_param_reruns_only_its_dependents(clone: Path, first_repro: str) -> None:
    """Last: it edits the clone's params (the hash check above reads its first dvc.lock)."""
    params = clone / "pipeline" / "params.yaml"
    data = yaml.safe_load(params.read_text())
    data["eval"]["seeds_per_cell"] = 1
    params.write_text(yaml.safe_dump(data, sort_keys=False))
    status = _run(["dvc", "status"], clone)
    assert "eval:" in status
    for stage in ("generate:", "train@mpc_plus:", "train_ppo:"):
        assert stage not in status
    out = _run(["dvc", "repro"], clone)
    assert "Running stage 'eval'" in out
    assert "Running stage 'generate'" not in out
    assert "Running stage 'train_impc'" not in out
    data["generate"]["seed"] += 1  # a generate param: generate changes (and, once rerun,
    params.write_text(yaml.safe_dump(data, sort_keys=False))  # its data changes train's deps)
    status = _run(["dvc", "status"], clone)
    assert "generate:" in status
    assert "train_ppo:" not in status  # PPO learns on the simulator, not from the logs
