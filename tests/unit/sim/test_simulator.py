"""Closed-loop simulator: batch invariance, seeded reproducibility, rates, noise, lost control."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from impc.control.pd import PDAttitudeController
from impc.dynamics.mixer import Mixer
from impc.dynamics.rotation import euler_to_quat
from impc.dynamics.vehicle import VehicleParams
from impc.metrics.attitude import rotation_rmse_rad
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import SimResult, Simulator, fly
from impc.sim.wind import WindDirection, WindKind

VEHICLE = VehicleParams()
TILT20 = Scenario(name="tilt20", duration_s=1.0, initial_euler_deg=(20.0, 20.0, 20.0))


def _digest(r: SimResult, i: int) -> str:
    h = hashlib.sha256()
    for a in (r.gt_state, r.gyro_rad_s, r.accel_m_s2, r.estimate, r.control, r.disturbance):
        h.update(np.ascontiguousarray(a[i]).tobytes())
    return h.hexdigest()


def test_a_flight_in_a_batch_equals_the_flight_alone_bit_for_bit() -> None:
    gust = TILT20.model_copy(
        update={"wind": WindSpec(kind=WindKind.STEP, speed_m_s=15.0, start_s=0.2, duration_s=0.3)}
    )
    alone = fly([FlightSpec(gust, 7)], PDAttitudeController(VEHICLE), VEHICLE)
    batch = fly(
        [FlightSpec(TILT20, 3), FlightSpec(gust, 7), FlightSpec(TILT20, 11)],
        PDAttitudeController(VEHICLE),
        VEHICLE,
    )
    assert _digest(alone, 0) == _digest(batch, 1)
    assert _digest(batch, 0) != _digest(batch, 2)  # different seeds, different noise


def test_same_seed_same_bytes_and_rates() -> None:
    a = fly([FlightSpec(TILT20, 5)], PDAttitudeController(VEHICLE), VEHICLE)
    b = fly([FlightSpec(TILT20, 5)], PDAttitudeController(VEHICLE), VEHICLE)
    assert _digest(a, 0) == _digest(b, 0)
    assert a.gyro_rad_s.shape == (1, 200, 3)  # 200 Hz IMU for 1 s
    assert a.estimate.shape == (1, 50, 12)  # 50 Hz control
    assert a.gt_state.shape == (1, 201, 13)
    assert np.all(np.diff(a.t_imu_ns) == 5_000_000)
    assert np.all(np.diff(a.t_ctrl_ns) == 20_000_000)


def test_noise_free_hover_stays_put_and_estimate_is_exact() -> None:
    hover = Scenario(name="hover", duration_s=1.0)
    r = fly([FlightSpec(hover, 0)], PDAttitudeController(VEHICLE), VEHICLE,
            SimConfig(noise_free=True))  # fmt: skip
    assert np.abs(r.gt_state[0, :, 0:3] - [0.0, 0.0, 10.0]).max() < 1e-9
    assert np.abs(r.estimate[0, :, 3:6]).max() < 1e-9
    assert np.abs(r.accel_m_s2[0] - [0.0, 0.0, VEHICLE.gravity_m_s2]).max() < 1e-9


def test_zero_order_hold_commands_respect_rotor_limits() -> None:
    r = fly([FlightSpec(TILT20, 1)], PDAttitudeController(VEHICLE), VEHICLE)
    f = Mixer(VEHICLE).to_rotors(torch.from_numpy(r.control[0]))
    assert f.min().item() >= VEHICLE.rotor_thrust_min_n - 1e-9
    assert f.max().item() <= VEHICLE.rotor_thrust_max_n + 1e-9
    assert f.max().item() > VEHICLE.rotor_thrust_max_n - 1e-6  # saturated at the 20° start


def test_classic_integrator_attitude_rmse_is_in_the_papers_range() -> None:
    # Paper Table 1: IMU+MPC attitude RMSE 7.7-8.4 x 1e-3 rad; the bar 5-10 x 1e-3.
    # Ten flights, 5 s each (the scenarios' length).
    hover = Scenario(name="tilt10", duration_s=5.0, initial_euler_deg=(10.0, 10.0, 10.0))
    r = fly([FlightSpec(hover, s) for s in range(10)], PDAttitudeController(VEHICLE), VEHICLE)
    rmse = []
    for i in range(10):
        q_est = euler_to_quat(torch.from_numpy(r.estimate[i, :, 3:6])).numpy()
        q_true = r.gt_state[i, ::4][: len(q_est), 6:10]
        rmse.append(rotation_rmse_rad(q_est, q_true))
    assert 5e-3 < float(np.mean(rmse)) < 10e-3


def test_strong_step_gust_loses_control_and_freezes() -> None:
    storm = Scenario(
        name="storm",
        duration_s=1.5,
        wind=WindSpec(
            kind=WindKind.STEP,
            speed_m_s=80.0,
            start_s=0.2,
            duration_s=1.0,
            direction=WindDirection.ALONG_HEADING,
        ),
    )
    r = fly([FlightSpec(storm, 0), FlightSpec(TILT20.model_copy(update={"duration_s": 1.5}), 0)],
            PDAttitudeController(VEHICLE), VEHICLE)  # fmt: skip
    assert r.lost.tolist() == [True, False]
    assert 0.2 < r.lost_time_s[0] < 1.5
    k = round(float(r.lost_time_s[0]) * 200)
    assert np.array_equal(r.gt_state[0, k + 1], r.gt_state[0, -1])  # frozen after loss


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"imu_rate_hz": 300.0}, "imu_rate_hz"),
        ({"control_rate_hz": 30.0}, "control_rate_hz"),
        ({"control_noise_std": -1.0}, "control_noise_std"),
    ],
)
def test_bad_config_names_the_parameter(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SimConfig(**kwargs)  # type: ignore[arg-type]


def test_nan_command_is_rejected() -> None:
    sim = Simulator([FlightSpec(TILT20, 0)], VEHICLE)
    with pytest.raises(ValueError, match="wrench_cmd"):
        sim.step(np.array([[np.nan, 0.0, 0.0, 0.0]]))
