"""The generate stage: outputs, determinism, atomicity, disjoint seeds and one-line errors."""

from __future__ import annotations

import hashlib
from pathlib import Path

import polars as pl
import pytest
import yaml
from typer.testing import CliRunner

from impc.cli import app
from impc.io.reader import read_flight, read_metadata
from impc.stages import generate as stage

TINY = {
    "paths": {"scenarios_dir": "scenarios", "sim_dir": "out/sim"},
    "generate": {
        "seed": 7,
        "batch_size": 4,
        "controller": {"horizon": 8},
        "train": {"scenarios": ["tilt", "gust"], "flights_per_scenario": 2},
        "test": {"scenarios": ["tilt"], "flights_per_scenario": 1},
    },
}


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    sc = tmp_path / "scenarios"
    sc.mkdir()
    (sc / "tilt.yaml").write_text("duration_s: 0.4\ninitial_euler_deg: [15, -10, 5]\n")
    (sc / "gust.yaml").write_text(
        "duration_s: 0.4\nwind: {kind: step, speed_m_s: 10, start_s: 0.1, duration_s: 0.2}\n"
    )
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(TINY))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_generate_writes_flights_index_and_is_deterministic(workdir: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["generate", "--params", "params.yaml"])
    assert res.exit_code == 0, res.output
    sim = workdir / "out" / "sim"
    index = pl.read_parquet(sim / "flights.parquet")
    assert index.height == 5
    assert set(index["split"]) == {"train", "test"}
    assert index["seed"].n_unique() == 5  # disjoint seeds
    assert {"id", "split", "scenario", "seed", "duration_s", "lost_control"} <= set(index.columns)
    first = _hashes(sim)
    assert len([k for k in first if k.endswith(".mcap")]) == 5
    flight = read_flight(sim / "train" / "train_tilt_000")
    assert flight.control is not None
    assert flight.imu.t_ns.shape == (80,)  # 0.4 s at 200 Hz
    meta = read_metadata(sim / "train" / "train_tilt_000").raw
    assert meta["controller"]["believed_vehicle"]["mass_kg"] == pytest.approx(2.25)
    assert meta["vehicle"]["mass_kg"] == pytest.approx(1.5)
    res = runner.invoke(app, ["generate", "--params", "params.yaml"])
    assert res.exit_code == 0, res.output
    assert _hashes(sim) == first  # same params, same bytes


def test_interrupted_generate_leaves_previous_output(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg, paths = stage.load_config(workdir / "params.yaml")
    stage.run(cfg, paths)
    before = _hashes(paths.sim_dir)
    calls = {"n": 0}
    real_write = stage.write_flight

    def flaky(out: Path, flight: object) -> None:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        real_write(out, flight)  # type: ignore[arg-type]

    monkeypatch.setattr(stage, "write_flight", flaky)
    cfg2, _ = stage.load_config(workdir / "params.yaml", ["seed=8"])
    with pytest.raises(KeyboardInterrupt):
        stage.run(cfg2, paths)
    assert _hashes(paths.sim_dir) == before
    assert not [p for p in paths.sim_dir.parent.iterdir() if p.name.startswith(".sim")]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "bogus=1"], "unknown config key 'generate.bogus'"),
        (["--set", "batch_size=many"], "generate.batch_size"),
        (["--set", "train.scenarios=[nope]"], "nope.yaml: scenario file not found"),
        (["--params", "missing.yaml"], "missing.yaml: file not found"),
        (["--set", "train.flights_of={hover: 3}"], "flights_of names scenarios not in"),
        (["--set", "train.flights_of={tilt: 0}"], "generate.train.flights_of.tilt"),
    ],
)
def test_bad_config_is_a_one_line_error(workdir: Path, args: list[str], needle: str) -> None:
    base = [] if "--params" in args else ["--params", "params.yaml"]
    res = CliRunner().invoke(app, ["generate", *base, *args])
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    assert needle in lines[0]
    assert not (workdir / "out" / "sim").exists()


def test_flight_seeds_are_disjoint_between_splits() -> None:
    train = {stage.flight_seed(1, "train", i) for i in range(500)}
    test = {stage.flight_seed(1, "test", i) for i in range(500)}
    assert len(train) == 500
    assert not train & test


def test_flights_of_overrides_the_count_of_one_scenario(workdir: Path) -> None:
    cfg, _ = stage.load_config(workdir / "params.yaml", ["train.flights_of={gust: 3}"])
    names = [f.flight_id for f in stage.plan(cfg, workdir / "scenarios") if f.split == "train"]
    assert names == ["train_tilt_000", "train_tilt_001", *(f"train_gust_{j:03d}" for j in range(3))]


def _with_vehicle(workdir: Path, vehicle_file: str | None) -> Path:
    data = {**TINY, "paths": {**TINY["paths"], "vehicle_file": vehicle_file}}
    path = workdir / f"params_{Path(vehicle_file or 'null').stem}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_generate_flies_the_vehicle_file_and_records_it(workdir: Path) -> None:
    iris_file = Path(__file__).resolve().parents[2] / "pipeline" / "vehicles" / "iris.yaml"
    quad = yaml.safe_load(iris_file.read_text(encoding="utf-8"))
    quad["name"] = "quad"
    quad["airframe"] |= {"mass_kg": 0.6, "motor_time_constant_s": 0.015, "control_delay_s": 0.008}
    quad["airframe"]["inertia_kgm2"] = [
        [0.3 * v for v in row] for row in quad["airframe"]["inertia_kgm2"]
    ]
    quad["imu"]["gyro_turn_on_bias_deg_s"] = 0.2
    (workdir / "quad.yaml").write_text(yaml.safe_dump(quad))
    runs = {}
    for name, vf in (("null", None), ("iris", str(iris_file)), ("quad", "quad.yaml")):
        cfg, paths = stage.load_config(_with_vehicle(workdir, vf))
        stage.run(cfg, paths.model_copy(update={"sim_dir": workdir / "out" / name}))
        runs[name] = _hashes(workdir / "out" / name)
    assert runs["iris"] == runs["null"]  # the Iris file is the Iris of the code, to the byte
    meta = read_metadata(workdir / "out" / "quad" / "train" / "train_tilt_000").raw
    assert meta["vehicle"]["mass_kg"] == 0.6
    assert meta["vehicle"]["inertia_kgm2"][0][0] == pytest.approx(0.3 * 0.029125)
    assert meta["vehicle"]["motor_time_constant_s"] == 0.015
    assert meta["vehicle"]["control_delay_s"] == 0.008
    assert meta["noise"]["imu"]["gyro_turn_on_bias_deg_s"] == 0.2
    iris = read_metadata(workdir / "out" / "iris" / "train" / "train_tilt_000").raw
    assert "motor_time_constant_s" not in iris["vehicle"]


def test_a_bad_vehicle_file_is_a_one_line_error(workdir: Path) -> None:
    (workdir / "heavy.yaml").write_text("name: heavy\nairframe: {mass_kg: -1}\nimu: {}\n")
    res = CliRunner().invoke(
        app, ["generate", "--params", str(_with_vehicle(workdir, "heavy.yaml"))]
    )
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert lines == ["error: heavy.yaml: missing vehicle key 'airframe.inertia_kgm2'"], res.output
