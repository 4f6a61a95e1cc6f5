"""``executor.kind: processes``: the smoke generate and eval flown on two worker processes
are the bytes of the local executor (the shards' flights do not depend on where they fly)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

import impc
from impc.cli import app

ROOT = Path(impc.__file__).resolve().parent.parent


def _params(work: Path, tag: str, executor: dict[str, Any]) -> Path:
    data = yaml.safe_load((ROOT / "pipeline" / "params-smoke.yaml").read_text())
    data["paths"] |= {"scenarios_dir": "scenarios", "sim_dir": f"sim_{tag}",
                      "models_dir": "models", "reports_dir": f"reports_{tag}"}  # fmt: skip
    data["paths"]["vehicle_file"] = str(ROOT / data["paths"]["vehicle_file"])
    data["generate"]["batch_size"] = 2  # 5 flights: 3 shards
    data["eval"] |= {"variants": ["imu_mpc", "imu_start_mpc"], "seeds_per_cell": 1,
                     "batch_size": 2}  # fmt: skip
    data["executor"] = executor
    p = work / f"params_{tag}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_smoke_generate_and_eval_on_worker_processes_are_the_local_bytes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc = tmp_path / "scenarios"
    sc.mkdir()
    for f in sorted((ROOT / "pipeline" / "scenarios").glob("*.yaml")):  # 5 s cut to 0.5 s
        sc.joinpath(f.name).write_text(
            re.sub(r"^duration_s: 5\.0$", "duration_s: 0.5", f.read_text(), flags=re.M)
        )
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    for tag, executor in (("local", {"kind": "local"}),
                          ("procs", {"kind": "processes", "workers": 2})):  # fmt: skip
        params = _params(tmp_path, tag, executor)
        for stage in ("generate", "eval"):
            res = runner.invoke(app, [stage, "--params", str(params)])
            assert res.exit_code == 0, res.output[-2000:]
    sim_local, sim_procs = _hashes(tmp_path / "sim_local"), _hashes(tmp_path / "sim_procs")
    assert len(sim_local) == 5 * 2 + 1  # 5 flights (MCAP + metadata) and the index
    assert sim_procs == sim_local
    rep_local, rep_procs = _hashes(tmp_path / "reports_local"), _hashes(tmp_path / "reports_procs")
    assert "flights.csv" in rep_local
    assert rep_procs == rep_local
