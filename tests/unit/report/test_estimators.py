"""The estimator table and its verdict: computed from the flights, cell by cell."""

from __future__ import annotations

import polars as pl

from impc.report.estimators import estimator_table, estimator_verdict, verdict_text
from impc.report.tables import aggregate

# (variant, kind, level) -> attitude errors (rad) of three seeds; a None row is a lost flight.
ERRORS = {
    ("imu_mpc", "initial", 10.0): [6e-3, 7e-3, 8e-3],
    ("imu_plus_mpc", "initial", 10.0): [5e-3, 5e-3, 5e-3],
    ("impc", "initial", 10.0): [7e-3, 7.5e-3, 8e-3],
    ("fusion_mpc", "initial", 10.0): [4e-3, 4e-3, 4e-3],
    ("madgwick_mpc", "initial", 10.0): [9e-3, 9e-3, 9e-3],
    ("imu_mpc", "impulse", 20.0): [5e-3, 5e-3, 6e-3],
    ("imu_plus_mpc", "impulse", 20.0): [8e-3, 8e-3, None],
    ("impc", "impulse", 20.0): [4e-3, 4e-3, 4e-3],
    ("fusion_mpc", "impulse", 20.0): [9e-3, 9e-3, 9e-3],
    ("madgwick_mpc", "impulse", 20.0): [None, None, None],
}


def _agg() -> pl.DataFrame:
    rows = []
    for (variant, kind, level), errs in ERRORS.items():
        for e in errs:
            rows.append(
                {
                    "variant": variant,
                    "kind": kind,
                    "level": level,
                    "lost_control": e is None,
                    "settling_time_s": 0.3,
                    "rmse_deg": 1.0,
                    "rmse_after_settle_deg": 0.5,
                    "sse_deg": 0.2,
                    "imu_rmse_rad": 1.0 if e is None else e,
                }
            )
    return aggregate(pl.DataFrame(rows))


NAMES = ["imu_mpc", "imu_plus_mpc", "impc", "madgwick_mpc", "fusion_mpc"]


def test_table_prints_each_estimator_and_names_the_lowest() -> None:
    table = estimator_table(_agg(), NAMES).to_dicts()
    assert [r["cell"] for r in table] == ["initial 10", "impulse 20"]
    first, gust = table
    assert first["IMU+MPC"] == "7.000 ± 1.000"
    assert first["iMPC"] == "7.500 ± 0.500"
    assert first["lowest"] == "Fusion+MPC"
    assert gust["IMU⁺+MPC"] == "8.000 ± 0.000"  # the lost flight is left out of the mean
    assert gust["Madgwick+MPC"] == "✗"  # every flight lost
    assert gust["lowest"] == "iMPC"
    assert "Mahony+MPC" not in first  # not evaluated, no column


def test_verdict_counts_cells_above_classic_and_below_a_filter() -> None:
    verdict = estimator_verdict(_agg(), NAMES)
    assert verdict["imu_plus_mpc"] == {
        "cells": 2,
        "above_classic_in": ["impulse 20"],  # 8.0e-3 vs 5.33e-3
        "a_filter_lower_in": {"initial 10": ["Fusion+MPC"]},
        "attitude_cells_of_classic": {"initial 10": 5.0 / 7.0},
    }
    assert verdict["impc"] == {
        "cells": 2,
        "above_classic_in": ["initial 10"],  # 7.5e-3 vs 7.0e-3
        "a_filter_lower_in": {"initial 10": ["Fusion+MPC"]},
        "attitude_cells_of_classic": {"initial 10": 7.5 / 7.0},
    }
    text = verdict_text(verdict, filters_flown=True)
    assert (
        "IMU⁺+MPC: attitude error **above** the classic IMU's in 1 of 2 cells: impulse 20." in text
    )
    assert "an AHRS filter is lower in 1 of 2 cells: initial 10 (Fusion+MPC)." in text
    assert "IMU⁺+MPC: attitude-cell error / the classic IMU's: initial 10 0.714." in text
    assert "iMPC: attitude-cell error / the classic IMU's: initial 10 1.071." in text


def test_without_filters_the_verdict_says_so() -> None:
    names = ["imu_mpc", "imu_plus_mpc"]
    verdict = estimator_verdict(_agg(), names)
    assert list(verdict) == ["imu_plus_mpc"]
    assert verdict["imu_plus_mpc"]["a_filter_lower_in"] == {}
    text = verdict_text(verdict, filters_flown=False)
    assert "No AHRS filter row was evaluated" in text
    assert "below every AHRS filter" not in text


def test_the_start_bias_rows_are_compared_with_classic_and_with_each_other() -> None:
    rows = [
        {
            "variant": v,
            "kind": "initial",
            "level": 10.0,
            "lost_control": False,
            "settling_time_s": 0.3,
            "rmse_deg": 1.0,
            "rmse_after_settle_deg": 0.5,
            "sse_deg": 0.2,
            "imu_rmse_rad": e,
        }
        for v, e in (("imu_mpc", 8e-3), ("imu_start_mpc", 2e-3), ("imu_plus_start_mpc", 3e-3))
    ]
    names = ["imu_mpc", "imu_start_mpc", "imu_plus_start_mpc"]
    agg = aggregate(pl.DataFrame(rows))
    table = estimator_table(agg, names).to_dicts()
    assert list(table[0]) == ["cell", "IMU+MPC", "IMU(start)+MPC", "IMU⁺(start)+MPC", "lowest"]
    assert table[0]["lowest"] == "IMU(start)+MPC"
    verdict = estimator_verdict(agg, names)
    assert verdict["imu_start_mpc"]["attitude_cells_of_classic"] == {"initial 10": 0.25}
    assert "attitude_cells_of_start" not in verdict["imu_start_mpc"]
    assert verdict["imu_plus_start_mpc"]["attitude_cells_of_start"] == {"initial 10": 1.5}
    text = verdict_text(verdict, filters_flown=False)
    assert (
        "IMU⁺(start)+MPC: attitude-cell error / IMU(start)+MPC's (the start bias alone, "
        "no network): initial 10 1.500." in text
    )
