"""The control gap: its parts from the 2 × 2 rows, and IMU+MPC flown at a swept belief."""

from __future__ import annotations

from pathlib import Path

import polars as pl
import pytest

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.evaluation.belief import fly_belief_sweep, worse_cells
from impc.evaluation.grid import Cell, fly_cells
from impc.evaluation.variants import Variant, load
from impc.report.belief import belief_table, gap_table, gap_text
from impc.report.tables import aggregate
from impc.sim.config import SimConfig
from impc.sim.scenario import load_scenario

REPO = Path(__file__).parents[3]


def _short(name: str) -> object:
    sc = load_scenario(REPO / "pipeline" / "scenarios" / f"{name}.yaml")
    return sc.model_copy(update={"duration_s": 1.5})


@pytest.fixture(scope="module")
def grid() -> tuple[list[Cell], pl.DataFrame]:
    """IMU+MPC (the 1.5 × guess) through two 1.5 s cells, two seeds each."""
    cells = [Cell("initial", 20.0, _short("tilt_20")), Cell("impulse", 15.0, _short("impulse_15"))]  # type: ignore[arg-type]
    truth = VehicleParams()
    fl = load(Variant.IMU_MPC, Path("unused"), truth.scaled(1.5, 1.5), MPCConfig())
    ((df, _),) = fly_cells([fl], cells, 2, truth, SimConfig(), 4242)
    return cells, df


def test_worse_cells_keep_their_grid_index_as_seed_index(
    grid: tuple[list[Cell], pl.DataFrame],
) -> None:
    cells, _ = grid
    check = pl.DataFrame(
        {
            "cell": ["initial 20", "impulse 15"],
            "ST (s) no worse": ["yes", "NO"],
            "SSE (°) no worse": ["yes", "yes"],
        }
    )
    (picked,) = worse_cells(check, cells)
    assert (picked.kind, picked.level, picked.seed_index) == ("impulse", 15.0, 1)


def test_sweep_at_the_guess_repeats_the_grid_flights_and_the_truth_differs(
    grid: tuple[list[Cell], pl.DataFrame],
) -> None:
    cells, main = grid
    check = pl.DataFrame({"cell": ["impulse 15"], "ST (s) no worse": ["NO"]})
    sweep = fly_belief_sweep(worse_cells(check, cells), [1.5, 1.0], VehicleParams(),
                             SimConfig(), 2, 4242, Path("unused"))  # fmt: skip
    gust = main.filter(pl.col("kind") == "impulse").sort("seed")
    at_guess = sweep.filter(pl.col("belief_factor") == 1.5).sort("seed")
    at_truth = sweep.filter(pl.col("belief_factor") == 1.0).sort("seed")
    assert at_guess["seed"].to_list() == gust["seed"].to_list()
    for col in ("settling_time_s", "rmse_deg", "sse_deg", "imu_rmse_rad"):
        assert at_guess[col].to_list() == gust[col].to_list(), col  # same flights, same bytes
    assert at_truth["rmse_deg"].to_list() != gust["rmse_deg"].to_list()
    table = belief_table(sweep).to_dicts()
    assert [r["believed mass & inertia (× truth)"] for r in table] == ["1", "1.5"]
    assert all(r["lost"] == "0/2" for r in table)


def _agg(values: dict[str, float]) -> pl.DataFrame:
    rows = [
        {
            "variant": v,
            "kind": "step",
            "level": 20.0,
            "lost_control": False,
            "settling_time_s": st,
            "rmse_deg": 1.0,
            "rmse_after_settle_deg": 0.5,
            "sse_deg": 0.2,
            "imu_rmse_rad": 5e-3,
        }
        for v, st in values.items()
    ]
    return aggregate(pl.DataFrame(rows))


def test_gap_parts_add_up_to_the_gap_and_the_text_names_the_largest() -> None:
    agg = _agg({"imu_mpc": 0.40, "imu_mpc_plus": 0.50, "imu_plus_mpc": 0.38, "impc": 0.47})
    (row,) = gap_table(agg, [("step", 20.0)]).to_dicts()
    assert row["ST (s) gap"] == "+0.070"
    assert row["ST (s) model"] == "+0.100"
    assert row["ST (s) estimator"] == "-0.020"
    assert row["ST (s) interaction"] == "-0.010"
    assert row["SSE (°) gap"] == "+0.000"
    text = gap_text(gap_table(agg, [("step", 20.0)]))
    assert "step 20, ST (s): iMPC +0.070 against IMU+MPC; the largest part is the model" in text
    assert "SSE" not in text.split("\n", 2)[2]  # no SSE gap, no SSE sentence


def test_a_missing_row_leaves_the_parts_blank() -> None:
    agg = _agg({"imu_mpc": 0.40, "impc": 0.47})
    (row,) = gap_table(agg, [("step", 20.0)]).to_dicts()
    assert row["ST (s) gap"] == ""
    assert row["ST (s) model"] == ""


def test_a_belief_the_rotors_cannot_hover_is_a_one_line_config_error() -> None:
    from impc.errors import ConfigError
    from impc.stages.eval import load_config

    with pytest.raises(ConfigError) as err:
        load_config(REPO / "pipeline" / "params.yaml", ["belief_factors=[1.0, 2.0]"])
    msg = str(err.value)
    assert "\n" not in msg
    assert "eval.belief_factors: 2 x the vehicle's mass cannot hover: it needs 29.42 N" in msg


def test_belief_text_states_the_trend_from_the_means() -> None:
    from impc.report.belief import belief_text

    rows = []
    for f, st in ((1.0, 0.50), (1.5, 0.40), (1.75, 0.30)):
        for seed, sse in ((1, 0.2), (2, 0.4 if f == 1.5 else 0.2)):
            rows.append({"variant": "imu_mpc", "kind": "step", "level": 10.0, "seed": seed,
                         "lost_control": False, "settling_time_s": st, "rmse_deg": 1.0,
                         "rmse_after_settle_deg": 0.5, "sse_deg": sse, "imu_rmse_rad": 5e-3,
                         "belief_factor": f})  # fmt: skip
    text = belief_text(pl.DataFrame(rows))
    assert "step 10, IMU+MPC's ST (s) falls as the believed mass and inertia grow" in text
    assert "(1 → 1.5 → 1.75 × truth: 0.500 → 0.400 → 0.300)" in text
    assert "IMU+MPC's SSE (°) is not monotone" in text  # 0.2 → 0.3 → 0.2
