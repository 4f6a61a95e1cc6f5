"""RotorPy evaluation helpers: parameter transfer, stacked controllers, the stage config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from torch import Tensor

from impc.dynamics.vehicle import VehicleParams
from impc.errors import ConfigError
from impc.evaluation.stacked import StackedController, stacked_estimator
from impc.rotorpy.grid import transfer
from impc.stages import eval_rotorpy as stage
from impc.stages import report_rotorpy
from impc.stages.sections import Paths

ROOT = Path(__file__).resolve().parents[3]


def test_transfer_keeps_the_relative_error_and_stays_physical() -> None:
    truth = VehicleParams()
    other = VehicleParams(mass_kg=0.5, inertia_kgm2=((3.65e-3, 0, 0), (0, 3.68e-3, 0),
                                                     (0, 0, 7.03e-3)))  # fmt: skip
    guess = truth.scaled(1.5, 1.5)
    moved = transfer(guess, truth, other)
    assert moved.mass_kg == pytest.approx(0.75)
    np.testing.assert_allclose(np.diag(moved.inertia_kgm2), 1.5 * np.diag(other.inertia_kgm2))
    J = ((0.03, 0.001, -0.0005), (0.001, 0.028, 0.0), (-0.0005, 0.0, 0.056))
    learned = truth.with_rigid_body(1.52, J)
    moved = transfer(learned, truth, other)
    Jm = np.asarray(moved.inertia_kgm2)
    np.testing.assert_allclose(np.diag(Jm) / np.diag(other.inertia_kgm2),
                               np.diag(J) / np.diag(truth.inertia_kgm2))  # fmt: skip
    corr = lambda A: A[0, 1] / np.sqrt(A[0, 0] * A[1, 1])  # noqa: E731
    assert corr(Jm) == pytest.approx(corr(np.asarray(J)))
    assert moved.arm_length_m == other.arm_length_m


class _Const:
    def __init__(self, value: float) -> None:
        self.value, self.batch = value, -1

    def reset(self, batch: int) -> None:
        self.batch = batch

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        return torch.full((x_est.shape[0], 4), self.value) + x_est[:, :1]


def test_stacked_controller_and_estimator_hand_each_part_its_slice() -> None:
    a, b = _Const(1.0), _Const(2.0)
    ctrl = StackedController([(a, 2), (b, 3)])
    ctrl.reset(5)
    assert (a.batch, b.batch) == (2, 3)
    x = torch.arange(5, dtype=torch.float64)[:, None].repeat(1, 12)
    u = ctrl(0.0, x)
    np.testing.assert_array_equal(u[:, 0].numpy(), [1, 2, 4, 5, 6])
    with pytest.raises(ValueError, match="batch"):
        ctrl.reset(4)
    R = np.tile(np.eye(3), (5, 1, 1))
    est = stacked_estimator([(None, 2), (None, 3)])(R, np.zeros((5, 3)), np.zeros((5, 3)))
    g = np.zeros((5, 4, 3))
    f = np.tile([0.0, 0.0, 9.80665], (5, 4, 1))
    est.update_block(g, f, 0.005)
    assert est.state12().shape == (5, 12)


def _params(tmp: Path, **changes: object) -> Path:
    data = yaml.safe_load((ROOT / "pipeline" / "params.yaml").read_text())
    data["eval_rotorpy"].update(changes)
    path = tmp / "params.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_stage_config_plans_the_cells_and_rejects_bad_values(tmp_path: Path) -> None:
    cfg, paths = stage.load_config(_params(tmp_path))
    cells, dryden = stage.plan_cells(cfg, ROOT / paths.scenarios_dir)
    kinds = [c.kind for c in cells]
    n = (len(cfg.initial_cells), len(cfg.impulse_cells), len(cfg.step_cells), len(dryden))
    expected = ["initial"] * n[0] + ["impulse"] * n[1] + ["step"] * n[2] + ["dryden"] * n[3]
    assert kinds == expected  # our grid's order, so a cell's seeds are its index's
    assert {c.scenario.name for c in cells if c.kind == "dryden"} == set(dryden)
    with pytest.raises(ConfigError, match="airframes"):
        stage.load_config(_params(tmp_path, airframes=["crazyflie"]))
    with pytest.raises(ConfigError, match="imu"):
        stage.load_config(_params(tmp_path, imu="bosch"))
    with pytest.raises(ConfigError, match="unknown config key"):
        stage.load_config(_params(tmp_path, speed=3))


def test_compare_names_the_missing_flights(tmp_path: Path) -> None:
    paths = Paths(scenarios_dir=tmp_path, models_dir=tmp_path,
                               reports_dir=tmp_path / "r", rotorpy_dir=tmp_path / "rp")  # fmt: skip
    with pytest.raises(Exception, match=r"missing flights \(run: impc-pipeline eval\)"):
        report_rotorpy.run(paths)
