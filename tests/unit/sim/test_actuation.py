"""Motor lag and control delay (issue 15): the step response, the shift, and the Iris's bytes."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from impc.control.pd import PDAttitudeController
from impc.dynamics.vehicle import VehicleParams
from impc.sim.actuation import Actuators, delay_steps
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import RigidBodyPlant, SimResult, fly
from impc.sim.vehicle_file import load_vehicle
from impc.sim.wind import WindKind

ROOT = Path(__file__).resolve().parents[3]
DT = 1e-3

# The sha256 of the flight below, flown by main e9e61b6 (before vehicles had a motor lag or a
# control delay): a vehicle with neither must still fly that code path, bit for bit.
BEFORE_ACTUATION = "61eff87f19a7c9bcc526bd7bf4440e1f3b8a0aadf88b47e631c7510ae7aabea2"
GUST = Scenario(
    name="tilt20", duration_s=0.5, initial_euler_deg=(20.0, -10.0, 5.0),
    wind=WindSpec(kind=WindKind.STEP, speed_m_s=12.0, start_s=0.1, duration_s=0.2),
)  # fmt: skip


def _digest(r: SimResult) -> str:
    h = hashlib.sha256()
    for a in (r.gt_state, r.gyro_rad_s, r.accel_m_s2, r.estimate, r.control, r.disturbance):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_a_step_through_a_15_ms_lag_reaches_63_percent_at_15_ms() -> None:
    act = Actuators(0.015, 0.0, DT, np.zeros((2, 4)))
    out = act.span(np.ones((2, 4)), 20)
    out = np.concatenate((out, act.span(np.ones((2, 4)), 20)), axis=1)  # across periods
    first = int(np.argmax(out[0, :, 0] >= 1.0 - math.exp(-1.0)))
    assert abs((first + 1) * DT - 0.015) <= DT + 1e-12  # ±1 physics step
    assert np.all(np.diff(out[0, :, 0]) > 0)
    assert np.all(out <= 1.0)
    assert np.array_equal(out[0], out[1])


def test_a_delay_of_8_ms_shifts_the_command_by_8_physics_steps() -> None:
    assert delay_steps(0.008, DT) == 8
    act = Actuators(0.0, 0.008, DT, np.full((1, 4), -1.0))
    out = np.concatenate([act.span(np.full((1, 4), float(k)), 20) for k in range(3)], axis=1)
    expected = np.concatenate((np.full(8, -1.0), np.repeat([0.0, 1.0, 2.0], 20)))[:60]
    assert np.array_equal(out[0, :, 0], expected)


def test_the_plant_delays_the_torque_by_8_steps() -> None:
    cfg = SimConfig(imu_rate_hz=1000.0, noise_free=True)  # the truth at every physics step
    sc = Scenario(name="hover", duration_s=0.1)
    omega = []
    for delay in (0.0, 0.008):
        v = VehicleParams(control_delay_s=delay)
        plant = RigidBodyPlant([FlightSpec(sc, 0)], 0.1, v, cfg)
        alive = np.ones(1, dtype=np.bool_)
        step = plant.hover + np.array([0.0, 0.05, 0.0, 0.0])
        runs = [plant.advance(k, (plant.hover if k == 0 else step)[None].copy(), alive)[0]
                for k in range(3)]  # fmt: skip
        omega.append(np.concatenate(runs, axis=1)[0, :, 10])
    now, late = omega
    assert np.all(late[: 20 + 8] == 0.0)
    assert late[20 + 8] > 0.0
    assert now[20] > 0.0
    np.testing.assert_allclose(late[28:], now[20:-8], rtol=1e-9, atol=1e-15)


def test_a_lagged_plant_flies_and_differs_from_the_iris() -> None:
    v = VehicleParams(motor_time_constant_s=0.015, control_delay_s=0.008)
    lagged = fly([FlightSpec(GUST, 3)], PDAttitudeController(v), v)
    iris = fly([FlightSpec(GUST, 3)], PDAttitudeController(v), VehicleParams())
    assert np.isfinite(lagged.gt_state).all()
    assert not lagged.lost[0]
    assert _digest(lagged) != _digest(iris)


def test_no_lag_and_no_delay_fly_the_old_code_path_bit_for_bit() -> None:
    iris = load_vehicle(ROOT / "pipeline" / "vehicles" / "iris.yaml").airframe
    explicit = VehicleParams(motor_time_constant_s=0.0, control_delay_s=0.0)
    for v in (iris, explicit):
        r = fly([FlightSpec(GUST, 3), FlightSpec(GUST, 4)], PDAttitudeController(v), v)
        assert _digest(r) == BEFORE_ACTUATION
