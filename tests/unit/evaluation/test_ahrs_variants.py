"""The AHRS variants (Madgwick/Mahony/Fusion + the nominal MPC) fly in the eval grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.ahrs import FilteredStrapdown
from impc.evaluation.grid import Cell, fly_cells
from impc.evaluation.names import AHRS_FILTER_OF, MODEL_OF
from impc.evaluation.variants import Variant, load
from impc.report.paper import VARIANT_LABELS
from impc.report.tables import aggregate, table1
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario
from impc.stages.eval import load_config

REPO = Path(__file__).parents[3]
AHRS = [Variant.MADGWICK_MPC, Variant.MAHONY_MPC, Variant.FUSION_MPC]


def test_ahrs_variants_need_no_model_and_fly_the_initial_guess(tmp_path: Path) -> None:
    guess = VehicleParams().scaled(1.5, 1.5)
    for v in AHRS:
        assert MODEL_OF[v] is None
        fl = load(v, tmp_path, guess, MPCConfig())  # tmp_path holds no model: none needed
        assert fl.believed == guess
        assert fl.estimator is not None
        est = fl.estimator(np.eye(3)[None], np.zeros((1, 3)), np.zeros((1, 3)))
        assert isinstance(est, FilteredStrapdown)
        assert est.filter.__class__.__name__.lower().startswith(AHRS_FILTER_OF[v])


def test_params_list_the_paper_rows_first_then_the_filters() -> None:
    cfg, _ = load_config(REPO / "pipeline" / "params.yaml")
    names = [v.value for v in cfg.variants]
    assert names == ["imu_mpc", "imu_plus_mpc", "imu_mpc_plus", "impc", "ppo",
                     "madgwick_mpc", "mahony_mpc", "fusion_mpc", "imu_start_mpc",
                     "imu_plus_start_mpc"]  # fmt: skip
    labels = ["Madgwick+MPC", "Mahony+MPC", "Fusion+MPC", "IMU(start)+MPC", "IMU⁺(start)+MPC"]
    assert [VARIANT_LABELS[n] for n in names[5:]] == labels


@pytest.fixture(scope="module")
def tiny_grid() -> pl.DataFrame:
    """IMU+MPC and the three filters: 1 cell (20° initial attitude), 1 seed, 1.5 s."""
    truth = VehicleParams()
    guess = truth.scaled(1.5, 1.5)
    sc = load_scenario(REPO / "pipeline" / "scenarios" / "tilt_20.yaml")
    cells = [Cell("initial", 20.0, sc.model_copy(update={"duration_s": 1.5}))]
    flyables = [load(v, Path("unused"), guess, MPCConfig()) for v in [Variant.IMU_MPC, *AHRS]]
    flown = fly_cells(flyables, cells, 1, truth, SimConfig(), 4242)
    return pl.concat([df for df, _ in flown])


def test_a_filter_variant_flies_in_the_grid(tiny_grid: pl.DataFrame) -> None:
    """Every variant keeps control; the filters' attitude-estimation error is finite, below
    0.1 rad, and not the classic integrator's (their attitude is another estimate)."""
    rows = {r["variant"]: r for r in tiny_grid.to_dicts()}
    assert list(rows) == ["imu_mpc", "madgwick_mpc", "mahony_mpc", "fusion_mpc"]
    assert len({r["seed"] for r in rows.values()}) == 1  # the same flight for every variant
    classic = rows["imu_mpc"]["imu_rmse_rad"]
    for v in AHRS:
        r = rows[v.value]
        assert not r["lost_control"]
        assert np.isfinite(r["imu_rmse_rad"])
        assert 0 < r["imu_rmse_rad"] < 0.1
        assert r["imu_rmse_rad"] != classic
        assert r["settling_time_s"] == r["settling_time_s"]  # settled (not NaN) within 1.5 s


def test_filter_rows_come_after_the_paper_rows_in_table1(tiny_grid: pl.DataFrame) -> None:
    t1 = table1(aggregate(tiny_grid), ["imu_mpc", *(v.value for v in AHRS)])
    at_20 = t1.filter(pl.col("initial (°)") == 20)
    assert at_20["method"].to_list() == ["IMU+MPC", "Madgwick+MPC", "Mahony+MPC", "Fusion+MPC"]
    paper_cols = [c for c in t1.columns if c.endswith(" paper")]
    assert all(at_20.row(i, named=True)[c] == "" for i in (1, 2, 3) for c in paper_cols)


def test_the_filters_gains_come_from_eval_ahrs(tmp_path: Path) -> None:
    """``eval.ahrs`` reaches the filter the variant flies; the params file holds each
    library's defaults, written out."""
    from impc.estimation.ahrs.config import AhrsConfig, MadgwickConfig

    cfg, _ = load_config(REPO / "pipeline" / "params.yaml")
    assert cfg.ahrs == AhrsConfig()
    gains = AhrsConfig(madgwick=MadgwickConfig(beta_rad_s=0.25))
    fl = load(Variant.MADGWICK_MPC, tmp_path, VehicleParams(), MPCConfig(), gains)
    assert fl.estimator is not None
    est = fl.estimator(np.eye(3)[None], np.zeros((1, 3)), np.zeros((1, 3)))
    assert isinstance(est, FilteredStrapdown)
    assert est.filter.beta == 0.25  # type: ignore[attr-defined]
    default = load(Variant.MADGWICK_MPC, tmp_path, VehicleParams(), MPCConfig()).estimator
    assert default is not None
    assert default(np.eye(3)[None], np.zeros((1, 3)), np.zeros((1, 3))).filter.beta == 0.033  # type: ignore[attr-defined]
