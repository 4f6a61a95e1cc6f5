"""kill -9 of generate, train and eval under DVC: nothing half-written is ever taken for an
output, `dvc checkout` brings the previous outputs back, and a rerun gives the same bytes.

One scratch repo (`dvc init --no-scm`) on the smoke params, shrunk further: every scenario
lasts 1 s, train runs 12 iterations with a checkpoint every 4, eval flies two variants on
one cell and one sweep speed. The kill points
are found by watching the files a stage writes (its temporary output folder, its checkpoint),
not by sleeping. Killed: the whole process group (dvc and the stage), as a crash would.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _env(repo: Path) -> dict[str, str]:
    # The stages run this checkout's code (the scratch copy of impc/ is what DVC hashes as
    # a dependency, same bytes): numba's cache is keyed by source path, and a copy at a new
    # path would compile the iLQR kernels afresh (minutes).
    return {**os.environ, "DVC_NO_ANALYTICS": "1", "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def _dvc(repo: Path, *args: str) -> str:
    res = subprocess.run(["dvc", *args], cwd=repo, env=_env(repo), capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout + res.stderr


def _digest(folder: Path) -> str | None:
    """sha256 over every file (relative path and bytes) of ``folder``; None when absent."""
    if not folder.exists():
        return None
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(folder).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def _lock_md5(repo: Path, stage: str) -> str:
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    return str(lock["stages"][stage]["outs"][0]["md5"])


def _kill_when(repo: Path, args: list[str], ready: Callable[[], bool]) -> None:
    """Start ``dvc *args``; the moment ``ready()`` holds, SIGKILL its whole process group."""
    proc = subprocess.Popen(["dvc", *args], cwd=repo, env=_env(repo), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    t0 = time.monotonic()
    try:
        while not ready():
            assert proc.poll() is None, f"dvc {args} ended before the kill point"
            assert time.monotonic() - t0 < 300, "kill point never reached"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _tmp_siblings(final: Path) -> list[Path]:
    return sorted(final.parent.glob(f".{final.name}.tmp-*"))


def _has(pattern: str, base: Path) -> Callable[[], bool]:
    return lambda: any(base.glob(pattern))


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    repo = tmp_path_factory.mktemp("kill") / "repo"
    repo.mkdir()
    shutil.copytree(ROOT / "impc", repo / "impc", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "pipeline", repo / "pipeline")
    for scenario in (repo / "pipeline" / "scenarios").glob("*.yaml"):
        data = yaml.safe_load(scenario.read_text())
        scenario.write_text(yaml.safe_dump(data | {"duration_s": 1.0}, sort_keys=False))
    shutil.copy(ROOT / ".dvcignore", repo / ".dvcignore")
    shutil.copytree(ROOT / "datasets" / "samples", repo / "datasets" / "samples")
    params = yaml.safe_load((ROOT / "pipeline" / "params-smoke.yaml").read_text())
    params["train"]["trainer"] |= {"iterations": 12, "checkpoint_every": 4}
    params["eval"] |= {
        "variants": ["imu_mpc", "imu_mpc_plus"],
        "seeds_per_cell": 1,
        "impulse_cells": [],
        "step_cells": [],
        "sweep": {"impulse": "impulse_10", "step": "step_10", "speeds_m_s": [20]},
    }
    (repo / "pipeline" / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    # eval here flies no learned denoiser and no PPO: it depends on mpc_plus only
    graph = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    graph["stages"]["eval"]["deps"] = [
        d
        for d in graph["stages"]["eval"]["deps"]
        if not d.endswith(("/imu_plus", "/imu_plus_start", "/impc", "/ppo"))
    ]
    (repo / "dvc.yaml").write_text(yaml.safe_dump(graph, sort_keys=False))
    _dvc(repo, "init", "--no-scm", "-q", "--force")
    _dvc(repo, "repro", "eval")  # the uninterrupted reference: generate, train@mpc_plus, eval
    return repo


def _check_killed_then_restored(repo: Path, stage: str, out: Path, ref: str) -> None:
    """After a kill: no partial output in place, DVC sees the stage as not done, checkout
    restores the previous bytes."""
    assert _digest(out) in (None, ref)  # the old output or none, never a partial one
    if _digest(out) is None:
        assert stage in _dvc(repo, "status", stage)
    _dvc(repo, "checkout", stage)
    assert _digest(out) == ref
    assert "up to date" in _dvc(repo, "status", stage)


def test_generate_killed_early_and_mid_write(repo: Path) -> None:
    sim = repo / "datasets" / "sim"
    ref, md5 = _digest(sim), _lock_md5(repo, "generate")
    # mid-write: the temporary folder already holds a flight
    _kill_when(repo, ["repro", "-f", "-s", "generate"], _has(".sim.tmp-*/*/*", sim.parent))
    assert _tmp_siblings(sim)  # it was killed while writing
    _check_killed_then_restored(repo, "generate", sim, ref)  # type: ignore[arg-type]
    # early: as soon as the stage made its temporary folder; then rerun to the end
    _kill_when(repo, ["repro", "-f", "-s", "generate"], _has(".sim.tmp-*", sim.parent))
    assert _digest(sim) in (None, ref)
    _dvc(repo, "repro", "-f", "-s", "generate")
    assert _digest(sim) == ref
    assert _lock_md5(repo, "generate") == md5
    assert not _tmp_siblings(sim)  # the killed runs' leftovers are gone


def test_train_killed_after_a_checkpoint_and_while_writing(repo: Path) -> None:
    models = repo / "datasets" / "models"
    out, ckpt = models / "mpc_plus", models / ".checkpoints" / "mpc_plus.pt"
    ref, md5 = _digest(out), _lock_md5(repo, "train@mpc_plus")
    assert not ckpt.exists()
    _kill_when(repo, ["repro", "-f", "-s", "train@mpc_plus"], ckpt.is_file)
    _check_killed_then_restored(repo, "train@mpc_plus", out, ref)  # type: ignore[arg-type]
    assert ckpt.is_file()  # the rerun resumes from it (iteration 4 or 8) ...
    _dvc(repo, "repro", "-f", "-s", "train@mpc_plus")
    assert _digest(out) == ref  # ... to the same bytes as the uninterrupted run
    assert not ckpt.exists()
    # killed while the finished model is being written: the old one stays or none is there
    _kill_when(repo, ["repro", "-f", "-s", "train@mpc_plus"], _has(".mpc_plus.tmp-*", models))
    _check_killed_then_restored(repo, "train@mpc_plus", out, ref)  # type: ignore[arg-type]
    _dvc(repo, "repro", "-f", "-s", "train@mpc_plus")
    assert _digest(out) == ref
    assert _lock_md5(repo, "train@mpc_plus") == md5


def test_eval_killed_while_writing_the_report(repo: Path) -> None:
    reports = repo / "datasets" / "reports"
    ref, md5 = _digest(reports), _lock_md5(repo, "eval")
    _kill_when(repo, ["repro", "-f", "-s", "eval"], _has(".reports.tmp-*/*", reports.parent))
    _check_killed_then_restored(repo, "eval", reports, ref)  # type: ignore[arg-type]
    _dvc(repo, "repro", "-f", "-s", "eval")
    assert _digest(reports) == ref
    assert _lock_md5(repo, "eval") == md5
    assert not _tmp_siblings(reports)
