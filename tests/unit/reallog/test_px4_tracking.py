"""PX4's own attitude tracking from a ULog, cross-checked against scipy's rotations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from scipy.spatial.transform import Rotation

from impc.errors import LogError
from impc.reallog.px4_tracking import attitude_tracking

SAMPLES = Path(__file__).parents[3] / "datasets" / "samples"
SITL = SAMPLES / "px4_sitl_mission_groundtruth.ulg"


def _scipy_reference(path: Path) -> tuple[float, int]:
    """The RMS angle between estimate and held setpoint in the air, by scipy."""
    topics = ("vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_land_detected")
    data = {d.name: d.data for d in ULog(str(path), list(topics)).data_list}
    att, sp, land = (data[t] for t in topics)
    t = att["timestamp"]
    i_land = np.searchsorted(land["timestamp"], t, side="right") - 1
    k = np.searchsorted(sp["timestamp"], t, side="right") - 1
    use = (i_land >= 0) & ~land["landed"][np.clip(i_land, 0, None)].astype(bool) & (k >= 0)
    wxyz = np.stack([att[f"q[{i}]"] for i in range(4)], -1)[use]
    wxyz_d = np.stack([sp[f"q_d[{i}]"] for i in range(4)], -1)[k[use]]
    r, r_d = Rotation.from_quat(wxyz[:, [1, 2, 3, 0]]), Rotation.from_quat(wxyz_d[:, [1, 2, 3, 0]])
    angle = (r_d.inv() * r).magnitude()
    return float(np.degrees(np.sqrt(np.mean(angle**2)))), int(use.sum())


def test_tracking_of_the_sitl_log_matches_scipy() -> None:
    ours = attitude_tracking(SITL)
    ref_deg, n = _scipy_reference(SITL)
    assert ours.samples == n
    assert ours.angle_rmse_deg == pytest.approx(ref_deg, rel=1e-6)
    assert 0.1 < ours.angle_rmse_deg < 5.0  # a mission flown by PX4's controller
    assert ours.roll_rmse_deg <= ours.angle_rmse_deg + 1e-9
    assert 5.0 < ours.in_air_s < 10.0
    assert 5.0 < ours.setpoint_rate_hz < 15.0  # 10 Hz logging of the setpoint


def test_a_log_without_land_detection_is_a_one_line_error() -> None:
    with pytest.raises(LogError) as err:
        attitude_tracking(SAMPLES / "px4_handheld_tilt.ulg")
    assert "no vehicle_land_detected" in str(err.value)
    assert "\n" not in str(err.value)
