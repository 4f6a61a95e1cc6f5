"""RotorPy as a plant: our integrator against RotorPy's own, a hover held, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from impc.control.closed_loop import MPCController
from impc.dynamics.rotation import quat_to_euler
from impc.rotorpy.plant import fly_rotorpy, torch_threads
from impc.rotorpy.rng import LegacyStream
from impc.rotorpy.vehicle import airframe
from impc.rotorpy.wind import GustWind, sample_wind
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.wind import WindDirection, WindKind

pytest.importorskip("rotorpy")
pytest.importorskip("roma")


@pytest.mark.parametrize("name", ["iris", "hummingbird"])
def test_fixed_step_rk4_matches_rotorpys_solve_ivp_over_1s(name: str) -> None:
    """Our RK4 on RotorPy's statedot vs RotorPy's own Multirotor.step (solve_ivp, tight
    tolerances), 1 s of 50 Hz held commands and a wind step: same trajectory to 1e-6."""
    from rotorpy.vehicles.multirotor import Multirotor

    from impc.rotorpy.physics import RotorPyPhysics, hover_state

    qp = airframe(name).quad_params
    ref = Multirotor(
        qp,
        control_abstraction="cmd_ctbm",
        aero=True,
        integrator_kwargs={"method": "DOP853", "rtol": 1e-12, "atol": 1e-12},
    )
    q0 = np.array([0.1, -0.05, 0.02, 1.0]) / np.linalg.norm([0.1, -0.05, 0.02, 1.0])
    s0 = hover_state(np.array([[0.0, 0.0, 10.0]]), q0[None], qp)
    st = {
        "x": s0[0, 0:3].copy(),
        "v": s0[0, 3:6].copy(),
        "q": s0[0, 6:10].copy(),
        "w": s0[0, 10:13].copy(),
        "wind": np.zeros(3),
        "rotor_speeds": s0[0, 16:20].copy(),
    }
    rng = np.random.default_rng(0)
    worst, worst_rotor = 0.0, 0.0
    with torch_threads(1):
        phys = RotorPyPhysics(qp, s0)
        for k in range(50):  # 50 control periods of 20 ms
            T = qp["mass"] * 9.81 * (1 + 0.1 * rng.standard_normal())
            M = 0.02 * qp["mass"] * rng.standard_normal(3)
            wind = np.array([3.0, -1.0, 0.5]) * (k >= 10)
            phys.command(np.array([T]), M[None])
            for _ in range(20):
                phys.step(1e-3, wind[None])
                st["wind"] = wind.copy()
                st = ref.step(st, {"cmd_thrust": T, "cmd_moment": M}, 1e-3)
            s = phys.s.numpy()[0]
            ref13 = np.r_[st["x"], st["v"], st["q"], st["w"]]
            worst = max(worst, float(np.abs(s[0:13] - ref13).max()))
            worst_rotor = max(worst_rotor, float(np.abs(s[16:] / st["rotor_speeds"] - 1.0).max()))
    assert worst < 1e-6  # position m, velocity m/s, quaternion, body rate rad/s
    assert worst_rotor < 1e-6  # rotor speeds, relative


def _hover_max_tilt_deg(duration_s: float) -> float:
    """IMU+MPC at the initial guess (+50 % mass and inertia) hovering RotorPy's Iris with its
    Epson-grade IMU: the largest true attitude angle over the flight, degrees."""
    af = airframe("iris")
    hover = Scenario(name="hover", duration_s=duration_s)
    res = fly_rotorpy([FlightSpec(hover, 7)], MPCController(af.vehicle.scaled(1.5, 1.5)), af)
    euler = quat_to_euler(torch.from_numpy(res.gt_state[0, :, 6:10])).numpy()
    assert not res.lost[0]
    return float(np.degrees(np.abs(euler)).max())


@pytest.mark.slow  # ~20 s on an idle 2-core machine (5000 RotorPy steps at B = 1)
def test_hover_with_our_controller_holds_attitude_within_1deg_for_5s() -> None:
    assert _hover_max_tilt_deg(5.0) < 1.0


def test_hover_with_our_controller_holds_attitude_within_1deg_for_1s() -> None:
    assert _hover_max_tilt_deg(1.0) < 1.0


def test_gust_wind_object_blows_our_profile_and_streams_restore_global_state() -> None:
    spec = WindSpec(kind=WindKind.IMPULSE, speed_m_s=20.0, start_s=0.2, duration_s=0.1)
    assert spec.direction is WindDirection.AGAINST_HEADING  # the default
    wind = GustWind(spec.profile(), heading_rad=np.pi / 2, flight_duration_s=1.0)
    np.random.seed(123)  # noqa: NPY002 (the global generator RotorPy draws from)
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    w = sample_wind(wind, LegacyStream(5), 1000, 1e-3)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    on = np.linalg.norm(w, axis=-1) > 0
    t_on, t_off = spec.profile().window_s(1.0)  # the window our simulator's kernel uses
    expected = [t_on <= k * 1e-3 < t_off for k in range(1000)]
    assert on.tolist() == expected
    assert on[200]
    assert not on[199]
    np.testing.assert_allclose(w[250], [0.0, -20.0, 0.0], atol=1e-12)
