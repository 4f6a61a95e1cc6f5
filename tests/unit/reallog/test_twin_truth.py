"""Known truth: a twin identified from our simulator's flight of a vehicle unlike the Iris
(issue 15's first bar: effectiveness within 2 %, inertia given the mass within 3 %, motor
lag and delay within 20 %)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from impc.io.reader import read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.identify import identify, write_twin
from impc.sim.vehicle_file import load_vehicle


def _rel(got: float, want: float) -> float:
    return abs(got - want) / abs(want)


@pytest.fixture(scope="module")
def twin(truth_flight: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Path:
    flight = read_flight(truth_flight["flight"], require=(TOPIC_IMU, TOPIC_CONTROL))
    cfg = TwinConfig(
        mass_kg=0.6, geometry_vehicle=truth_flight["vehicle_file"], bootstrap={"replicates": 8}
    )
    out = tmp_path_factory.mktemp("twin") / "small_quad"
    write_twin(out, *identify(flight, cfg, truth_flight["flight"], "small_quad"))
    return out


def test_effectiveness_within_2_percent(twin: Path, truth_flight: dict[str, Any]) -> None:
    q = json.loads((twin / "twin.json").read_text())["quantities"]
    assert _rel(q["thrust_effectiveness_m_s2"]["value"], truth_flight["thrust_gain_m_s2"]) < 0.02
    for a, ax in enumerate("xyz"):
        got = q[f"torque_effectiveness_{ax}_rad_s2"]["value"]
        assert _rel(got, truth_flight["torque_gain_rad_s2"][a]) < 0.02, ax


def test_twin_vehicle_file_inertia_lag_delay(twin: Path, truth_flight: dict[str, Any]) -> None:
    vf = load_vehicle(twin / "vehicle.yaml")
    truth = truth_flight["vehicle"]
    J, J_true = np.diag(vf.airframe.inertia_kgm2), np.diag(np.asarray(truth.inertia_kgm2))
    assert (np.abs(J - J_true) / J_true).max() < 0.03
    assert vf.airframe.mass_kg == 0.6
    assert _rel(vf.airframe.rotor_thrust_max_n, truth.rotor_thrust_max_n) < 0.02
    assert _rel(vf.airframe.motor_time_constant_s, 0.015) < 0.2
    assert _rel(vf.airframe.control_delay_s, 0.008) < 0.2
    assert vf.airframe.arm_length_m == pytest.approx(0.15)


def test_report_intervals_and_usage(twin: Path) -> None:
    rep = json.loads((twin / "twin.json").read_text())
    for key, q in rep["quantities"].items():
        if key != "hover_throttle_mean_setpoint":
            lo, hi = q["ci"]
            assert lo <= hi, key
    ci = rep["quantities"]["inertia_xx_kgm2"]["ci"]
    assert 0.0 < ci[1] - ci[0] < 0.01 * rep["quantities"]["inertia_xx_kgm2"]["value"]
    used = rep["used"]
    assert 7.0 < used["usable_s"] <= used["airborne_s"] <= 8.0
    assert used["imu_rate_hz"] == pytest.approx(250.0)
    assert rep["assumptions"]["geometry"].startswith("assumed: the X geometry of")
    assert any(n["quantity"].startswith("imu") for n in rep["not_identified"])


def test_without_mass_stays_per_kilogram(truth_flight: dict[str, Any], tmp_path: Path) -> None:
    flight = read_flight(truth_flight["flight"], require=(TOPIC_IMU, TOPIC_CONTROL))
    cfg = TwinConfig(geometry_vehicle=truth_flight["vehicle_file"], bootstrap={"replicates": 0})
    twin, rep = identify(flight, cfg, truth_flight["flight"], "small_quad")
    assert twin.airframe.mass_kg == 1.0
    assert rep["units"] == "effectiveness (unit mass)"
    J_true = truth_flight["vehicle"].inertia_kgm2[0][0] / 0.6  # per kg
    assert _rel(twin.airframe.inertia_kgm2[0][0], J_true) < 0.03
    assert rep["quantities"]["inertia_xx_kgm2"]["ci"] is None
    assert any("no mass" in n["why"] for n in rep["not_identified"])
