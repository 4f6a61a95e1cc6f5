"""Aggregation, paper-layout tables, breaking speeds and variant loading errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import polars as pl
import pytest

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.evaluation.sweep import breaking_speeds
from impc.evaluation.variants import Variant, learned_vehicle, load
from impc.report.tables import aggregate, table1, table2, to_markdown


def _flight(
    variant: str, kind: str, level: float, st: float, lost: bool = False
) -> dict[str, object]:
    return {
        "variant": variant, "kind": kind, "level": level, "seed": 0,
        "settling_time_s": st, "rmse_deg": 2.0, "rmse_after_settle_deg": 0.5,
        "sse_deg": 0.2, "imu_rmse_rad": 0.007, "lost_control": lost,
    }  # fmt: skip


def test_aggregate_and_table1_put_ours_beside_the_paper() -> None:
    flights = pl.DataFrame(
        [_flight("imu_mpc", "initial", 20.0, st) for st in (0.30, 0.34)]
        + [_flight("imu_mpc", "initial", 20.0, math.nan, lost=True)]
    )
    agg = aggregate(flights)
    row = agg.to_dicts()[0]
    assert row["flights"] == 3
    assert row["lost"] == 1
    assert row["settling_time_s_mean"] == pytest.approx(0.32)
    assert row["imu_rmse_rad_mean"] == pytest.approx(7.0)  # reported in 1e-3 rad
    t1 = table1(agg, ["imu_mpc"])
    r20 = t1.filter(pl.col("initial (°)") == 20).to_dicts()[0]
    assert r20["ST (s) ours"] == "0.320 ± 0.028"
    assert r20["ST (s) paper"] == "0.336"  # paper Table 1, IMU+MPC, 20°
    assert r20["lost"] == "1/3"
    assert "| IMU+MPC | 20 |" in to_markdown(t1)


def test_table2_marks_the_papers_lost_control() -> None:
    agg = aggregate(pl.DataFrame([_flight("ppo", "impulse", 15.0, 0.5)]))
    t2 = table2(agg, ["ppo"], [15])
    row = t2.to_dicts()[0]
    assert row["impulse ST (s) paper"] == "✗"
    assert row["impulse ST (s) ours"] == "0.500 ± 0.000"


def test_breaking_speed_is_the_first_speed_where_half_the_seeds_are_lost() -> None:
    rows = []
    for speed, lost in ((20.0, [False] * 4), (30.0, [True] + [False] * 3),
                        (40.0, [True, True, False, False]), (50.0, [True] * 4)):  # fmt: skip
        rows += [_flight("impc", "sweep_step", speed, 0.5, lo) for lo in lost]
    br = breaking_speeds(pl.DataFrame(rows)).to_dicts()[0]
    assert br["kind"] == "step"
    assert br["breaking_speed_m_s"] == 40.0
    assert br["max_safe_speed_m_s"] == 20.0
    never = breaking_speeds(pl.DataFrame([_flight("impc", "sweep_impulse", 10.0, 0.1)]))
    assert math.isnan(never.to_dicts()[0]["breaking_speed_m_s"])


def test_missing_model_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(
        ImpcError,
        match=r"no trained model for variant impc \(run: impc-pipeline train --variant impc\)",
    ):
        load(Variant.IMPC, tmp_path, VehicleParams(), MPCConfig())
    assert load(Variant.IMU_MPC, tmp_path, VehicleParams(), MPCConfig()).estimator is None


def test_learned_vehicle_reads_mass_and_inertia(tmp_path: Path) -> None:
    (tmp_path / "learned_params.json").write_text(json.dumps(
        {"mass_kg": 1.49, "inertia_kgm2": [[0.03, 0, 0], [0, 0.029, 0], [0, 0, 0.055]]}
    ))  # fmt: skip
    v = learned_vehicle(tmp_path, VehicleParams())
    assert v.mass_kg == pytest.approx(1.49)
    assert v.inertia_kgm2[1][1] == pytest.approx(0.029)
    (tmp_path / "learned_params.json").write_text("{}")
    with pytest.raises(ImpcError, match="unreadable learned parameters"):
        learned_vehicle(tmp_path, VehicleParams())


def test_claims_flag_the_cells_where_impc_is_worse() -> None:
    from impc.report.tables import claims

    flights = pl.DataFrame(
        [_flight("imu_mpc", "initial", 10.0, 0.30), _flight("impc", "initial", 10.0, 0.28),
         _flight("imu_mpc", "step", 20.0, 0.60), _flight("impc", "step", 20.0, 0.65)]
    )  # fmt: skip
    rows = {r["cell"]: r for r in claims(aggregate(flights)).to_dicts()}
    assert rows["initial 10"]["ST (s) no worse"] == "yes"
    assert rows["step 20"]["ST (s) no worse"] == "NO"
    assert rows["step 20"]["SSE (°) no worse"] == "yes"  # equal SSE is no worse


def test_table3_reports_percent_errors_beside_the_paper() -> None:
    from impc.report.tables import table3

    rep = {"objective": "replay", "errors": {"mass_err": 0.002, "Jxx_err": -0.0133,
                                             "Jyy_err": 0.0, "Jzz_err": 0.05}}  # fmt: skip
    row = table3({"mpc_plus": rep}).to_dicts()[0]
    assert row["mass error (%)"] == "+0.20"
    assert row["Jxx error (%)"] == "-1.33"
    assert row["Jzz error (%)"] == "+5.00"
    assert row["paper mass / MOI (%)"] == "≤ 1.69 / ≤ 3.41"
