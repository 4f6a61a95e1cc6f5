"""PX4's own attitude tracking from a ULog, cross-checked against scipy's rotations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from scipy.spatial.transform import Rotation

from impc.errors import LogError
from impc.reallog.px4_tracking import attitude_tracking
from impc.reallog.setpoint_steps import setpoint_steps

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


def _wxyz(roll_deg: np.ndarray) -> np.ndarray:
    return Rotation.from_euler("x", roll_deg[:, None], degrees=True).as_quat(scalar_first=True)


def test_a_first_order_response_to_a_10_deg_step_settles_in_closed_form() -> None:
    """Steps at 1 s (10°, τ = 0.1 s), 4 s (10°, an undamped 2 Hz swing: not settled),
    7 s (3°: too small), 9 s (10° but released after 0.5 s: no hold) and the release
    (the log ends 0.8 s after it: no hold)."""
    t_s = np.arange(0.0, 10.3, 1e-3)
    sp = np.zeros_like(t_s)
    sp[t_s >= 1.0] = 10.0
    sp[t_s >= 4.0] = 20.0
    sp[t_s >= 7.0] = 23.0
    sp[(t_s >= 9.0) & (t_s < 9.5)] = 33.0
    tau_s = 0.1
    roll = sp.copy()
    first = (t_s >= 1.0) & (t_s < 4.0)
    roll[first] = 10.0 * (1.0 - np.exp(-(t_s[first] - 1.0) / tau_s))
    hold_end_s = 5.1  # the end of the rise (4.1 s) + the 1 s hold
    swing = (t_s >= 4.0) & (t_s < 7.0)
    roll[swing] = 20.0 + 5.0 * np.cos(2 * np.pi * 2.0 * (hold_end_s - t_s[swing]))
    t_us = np.round(t_s * 1e6).astype(np.int64)
    steps = setpoint_steps(t_us, _wxyz(roll), _wxyz(sp), step_min_deg=5.0, hold_s=1.0)
    assert [round(s.t_s, 6) for s in steps] == [1.0, 4.0]
    assert [s.size_deg for s in steps] == pytest.approx([10.0, 10.0], abs=1e-9)
    # |e| = 10 e^(-t/τ) leaves the ±1.5° band (around a steady ~0) at τ ln(10/1.5)
    assert steps[0].settling_s == pytest.approx(tau_s * np.log(10.0 / 1.5), abs=1.5e-3)
    assert steps[1].settling_s is None  # ends at the peak of the swing, 5° from its mean


def test_step_fields_of_the_sample_logs() -> None:
    """Neither sample holds a step of 5°: the mission's setpoint drifts by < 4° between
    messages and the stabilized flight's is a stick pilot's continuous one; at 2° the
    stabilized flight has two, both settled."""
    for name in ("px4_sitl_mission_groundtruth", "px4_real_flight_stabilized"):
        ours = attitude_tracking(SAMPLES / f"{name}.ulg")
        assert (ours.steps_found, ours.steps_settled, ours.steps) == (0, 0, ())
        assert ours.settling_median_s is None
        assert ours.settling_max_s is None
        assert "the log has none" in ours.steps_note
    small = attitude_tracking(SAMPLES / "px4_real_flight_stabilized.ulg", step_min_deg=2.0)
    assert small.steps_found == 2
    assert small.steps_settled <= small.steps_found
    assert all(s.size_deg >= 2.0 for s in small.steps)
    assert all(0.0 <= s.t_s <= 200.0 for s in small.steps)  # seconds from the log's start
    assert small.settling_median_s is not None
    assert small.settling_max_s is not None
    assert 0.0 <= small.settling_median_s <= small.settling_max_s < 1.0
    doc = json.loads(json.dumps(small.to_json()))
    assert doc["steps"][0]["size_deg"] == pytest.approx(small.steps[0].size_deg)
