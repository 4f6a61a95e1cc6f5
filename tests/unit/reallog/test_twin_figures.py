"""The twin evaluation's figures: same bytes twice, and the values plotted are the table's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest
from scipy.spatial.transform import Rotation

from impc.report.tables import aggregate
from impc.report.twin_figures import attitude_pair, metric_bars
from impc.sim.plant import SimResult

LABELS = {"imu_mpc": "IMU+MPC (nominal)", "imu_mpc_plus": "IMU+MPC⁺ (twin)"}


def _flights() -> pl.DataFrame:
    rows = []
    for v, offset in (("imu_mpc", 1.0), ("imu_mpc_plus", 0.0)):
        for kind, level in (("initial", 20.0), ("step", 10.0)):
            for seed, x in enumerate((1.0, 2.0, 3.0)):
                rows.append({"variant": v, "kind": kind, "level": level, "seed": seed,
                             "settling_time_s": 0.1 * x + offset, "rmse_deg": x + offset,
                             "rmse_after_settle_deg": x, "sse_deg": x, "imu_rmse_rad": x,
                             "lost_control": v == "imu_mpc" and kind == "step"})  # fmt: skip
    return pl.DataFrame(rows)


def test_metric_bars_plot_the_table_values_and_repeat_their_bytes(tmp_path: Path) -> None:
    agg = aggregate(_flights())
    tracking = {"angle_rmse_deg": 1.26, "settling_median_s": None}
    got = metric_bars(agg, LABELS, tracking, tmp_path / "a.png")
    again = metric_bars(agg, LABELS, tracking, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert got["cells"] == again["cells"] == ["initial 20", "step 10"]
    mean, std = got["rmse_deg"]["imu_mpc"]
    assert mean[0] == pytest.approx(3.0)  # seeds 2, 3, 4
    assert std[0] == pytest.approx(1.0)
    assert np.isnan(mean[1])  # every nominal step flight lost: no bar
    mean, std = got["settling_time_s"]["imu_mpc_plus"]
    assert mean == pytest.approx([0.2, 0.2])
    assert std == pytest.approx([0.1, 0.1])
    assert got["reference"] == {"rmse_deg": 1.26, "settling_time_s": None}
    none = metric_bars(agg, LABELS, {"not_measured": "no log"}, tmp_path / "c.png")
    assert none["reference"] == {"rmse_deg": None, "settling_time_s": None}
    assert (tmp_path / "c.png").read_bytes() != (tmp_path / "a.png").read_bytes()


def _result(roll_deg: float) -> SimResult:
    n = 50
    q = Rotation.from_euler("ZYX", [5.0, -3.0, roll_deg], degrees=True).as_quat(scalar_first=True)
    gt = np.zeros((2, n, 13))
    gt[:, :, 6:10] = q
    z = np.zeros((2, n, 3))
    return SimResult(
        t_gt_ns=np.arange(n, dtype=np.int64) * 10_000_000, t_imu_ns=np.arange(1, n, dtype=np.int64),
        t_ctrl_ns=np.arange(n, dtype=np.int64), gt_state=gt, gyro_rad_s=z, accel_m_s2=z,
        estimate=np.zeros((2, n, 12)), control=np.zeros((2, n, 4)), disturbance=np.zeros((2, n, 6)),
        lost=np.zeros(2, dtype=bool), lost_time_s=np.full(2, np.nan), gyro_cov=np.eye(3),
        accel_cov=np.eye(3),
    )  # fmt: skip


def test_attitude_pair_plots_each_rows_roll_pitch_yaw(tmp_path: Path) -> None:
    kept = {"imu_mpc": _result(20.0), "imu_mpc_plus": _result(-7.0)}
    got = attitude_pair(kept, LABELS, tmp_path / "a.png", "t")
    attitude_pair(kept, LABELS, tmp_path / "b.png", "t")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert got["t_s"][-1] == pytest.approx(0.49)
    assert got["imu_mpc"][0] == pytest.approx([20.0, -3.0, 5.0])
    assert got["imu_mpc_plus"][-1] == pytest.approx([-7.0, -3.0, 5.0])
