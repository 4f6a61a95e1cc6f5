"""RotorPy rows beside ours: layout, order, and the deltas of metrics.json."""

from __future__ import annotations

import polars as pl
import pytest

from impc.report.cross_tables import cross_metrics, cross_report, cross_tables


def _flights(sim: str, st: float, lost: bool = False) -> pl.DataFrame:
    rows = []
    for kind, level in (("initial", 20.0), ("impulse", 10.0), ("dryden", 250.0),
                        ("sweep_step", 40.0)):  # fmt: skip
        if kind == ("dryden" if sim == "ours" else "sweep_step"):
            continue  # ours has no Dryden cell, RotorPy no sweep
        for seed in range(3):
            row = {"variant": "imu_mpc", "kind": kind, "level": level, "seed": seed,
                   "settling_time_s": st + 0.01 * seed, "rmse_deg": 1.0,
                   "rmse_after_settle_deg": 0.3, "sse_deg": 0.4, "imu_rmse_rad": 6e-3,
                   "lost_control": lost and seed == 0}  # fmt: skip
            if sim != "ours":
                row |= {"airframe": sim, "peak_aero_force_n": 12.0, "wind_rms_m_s": 1.5}
            rows.append(row)
    return pl.DataFrame(rows)


def test_rotorpy_rows_sit_beside_ours() -> None:
    ours = _flights("ours", 0.4)
    rp = pl.concat([_flights("iris", 0.5), _flights("hummingbird", 0.3, lost=True)])
    t1, t2, td = cross_tables(ours, rp)
    assert t1["simulator"].to_list() == ["ours", "RotorPy (Iris)", "RotorPy (Hummingbird)"]
    assert t1["lost"].to_list() == ["0/3", "0/3", "1/3"]
    assert t1["ST (s)"][0] == "0.410 ± 0.010"
    assert t2["peak aero force (N)"].to_list() == ["", "12.00", "12.00"]
    assert td["simulator"].to_list() == ["RotorPy (Iris)", "RotorPy (Hummingbird)"]
    assert td["RMS wind (m/s)"][0] == "1.50"
    m = cross_metrics(ours, rp)
    assert m["iris"]["imu_mpc"]["initial_20"]["delta_settling_time_s"] == pytest.approx(0.1)
    assert "dryden_250" not in m["iris"]["imu_mpc"]  # ours has no Dryden cell
    text = cross_report(t1, t2, td, rp)
    assert "RotorPy (Hummingbird)" in text
    assert "3 seeds per cell" in text
