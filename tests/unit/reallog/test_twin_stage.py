"""``impc-pipeline train --variant twin``: the stage end to end on the known-truth flight."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml
from typer.testing import CliRunner

from impc.cli import app
from impc.sim.vehicle_file import load_vehicle


def _params(tmp: Path) -> Path:
    p = tmp / "params.yaml"
    doc = {"paths": {"models_dir": str(tmp / "models")},
           "train_twin": {"fit": {"bootstrap": {"replicates": 2}}}}  # fmt: skip
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


def test_cli_writes_the_twin_and_repeats_its_bytes(
    truth_flight: dict[str, Any], tmp_path: Path
) -> None:
    params, flight = _params(tmp_path), truth_flight["flight"]
    args = ["train", "--variant", "twin", "--data", str(flight), "--params", str(params),
            "--set", "vehicle.mass_kg=0.6",
            "--set", f"vehicle.geometry_file={truth_flight['vehicle_file']}"]  # fmt: skip
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    out = tmp_path / "models" / "twin" / "small_quad"
    assert first.output.strip() == f"wrote {out}"
    report = (out / "twin.json").read_bytes()
    vf = load_vehicle(out / "vehicle.yaml")
    assert vf.name == "twin_small_quad"
    assert (
        abs(vf.airframe.inertia_kgm2[2][2] / truth_flight["vehicle"].inertia_kgm2[2][2] - 1) < 0.03
    )
    assert json.loads(report)["bootstrap_replicates"] == 2
    assert CliRunner().invoke(app, args).exit_code == 0
    assert (out / "twin.json").read_bytes() == report  # seeded: the same bytes


def test_cli_twin_needs_data(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app, ["train", "--variant", "twin", "--params", str(_params(tmp_path))]
    )
    assert res.exit_code == 1
    assert res.output.strip() == ("error: train --variant twin needs --data (an ingested flight "
                                  "folder)")  # fmt: skip
