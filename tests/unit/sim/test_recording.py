"""A simulated flight becomes a FlightLog with the schema's topics, truncated at loss of control."""

from __future__ import annotations

import numpy as np
import torch

from impc.control.pd import PDAttitudeController
from impc.dynamics.rotation import quat_to_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec
from impc.sim.recording import flight_log
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import fly
from impc.sim.wind import WindKind

V = VehicleParams()


def test_topics_rates_and_frames() -> None:
    wind = WindSpec(kind=WindKind.STEP, speed_m_s=15.0, start_s=0.2, duration_s=0.3)
    gust = Scenario(name="g", duration_s=1.0, initial_euler_deg=(10.0, 0.0, 30.0), wind=wind)
    sim = fly([FlightSpec(gust, 3)], PDAttitudeController(V), V)
    log = flight_log(sim, 0, {"seed": 3})
    assert log.imu.t_ns.shape == (200,)
    assert log.ground_truth is not None
    assert log.ground_truth.t_ns[0] == 0
    assert log.control is not None
    assert log.control.t_ns.shape == (50,)
    assert np.array_equal(log.control.force_n[:, 2], sim.control[0, :, 0])
    assert log.metadata["lost_control"] is False
    # /disturbance is in the body frame: rotating it back gives the world-frame wind force.
    assert log.disturbance is not None
    R = quat_to_matrix(torch.from_numpy(sim.gt_state[0, 1:, 6:10])).numpy()
    f_w = np.einsum("nij,nj->ni", R, log.disturbance.force_n)
    assert np.allclose(f_w, sim.disturbance[0, :, 0:3], atol=1e-12)
    assert np.abs(f_w[40:100, 0]).max() > 5.0  # 0.5 C_d rho A 15^2 = 11 N during the gust


def test_lost_flight_log_ends_at_the_loss() -> None:
    wind = WindSpec(kind=WindKind.STEP, speed_m_s=80.0, start_s=0.2, duration_s=1.0)
    storm = Scenario(name="s", duration_s=1.5, wind=wind)
    sim = fly([FlightSpec(storm, 0)], PDAttitudeController(V), V)
    assert sim.lost[0]
    log = flight_log(sim, 0, {})
    end_ns = round(float(sim.lost_time_s[0]) * 1e9)
    assert log.imu.t_ns[-1] == end_ns
    assert log.control is not None
    assert log.control.t_ns[-1] < end_ns
    assert log.metadata["lost_control"] is True
