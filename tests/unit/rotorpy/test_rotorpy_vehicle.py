"""Our vehicle ↔ RotorPy's quad_params: the mapping round-trips and allocates like our mixer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.rotorpy.vehicle import RotorPyExtras, airframe, from_rotorpy, to_rotorpy

pytest.importorskip("rotorpy")


def _same(a: VehicleParams, b: VehicleParams) -> None:
    assert a.mass_kg == pytest.approx(b.mass_kg, rel=1e-12)
    np.testing.assert_allclose(a.inertia_kgm2, b.inertia_kgm2, rtol=1e-12, atol=1e-15)
    assert a.arm_length_m == pytest.approx(b.arm_length_m, rel=1e-9)
    assert a.arm_angle_rad == pytest.approx(b.arm_angle_rad, rel=1e-9)
    assert a.rotor_thrust_min_n == pytest.approx(b.rotor_thrust_min_n, abs=1e-12)
    assert a.rotor_thrust_max_n == pytest.approx(b.rotor_thrust_max_n, rel=1e-12)
    assert a.yaw_moment_coeff_m == pytest.approx(b.yaw_moment_coeff_m, rel=1e-12)


@pytest.mark.parametrize(
    "vehicle",
    [
        VehicleParams(),
        VehicleParams().scaled(0.7, 1.3),
        VehicleParams(
            inertia_kgm2=((0.03, 0.001, 0.0), (0.001, 0.031, 0.0005), (0.0, 0.0005, 0.05)),
            rotor_thrust_min_n=0.2,
        ),
    ],
)
def test_ours_to_rotorpy_and_back(vehicle: VehicleParams) -> None:
    extras = RotorPyExtras(motor_time_constant_s=0.02, rotor_drag_kg_rad=1e-4)
    back, back_extras = from_rotorpy(to_rotorpy(vehicle, extras))
    _same(back, vehicle)
    assert back_extras.motor_time_constant_s == 0.02
    assert back_extras.thrust_coeff_n_s2 == extras.thrust_coeff_n_s2
    assert back_extras.rotor_hub_height_m == extras.rotor_hub_height_m


def test_hummingbird_to_ours_and_back() -> None:
    from rotorpy.vehicles.hummingbird_params import quad_params

    vehicle, extras = from_rotorpy(dict(quad_params))
    assert vehicle.mass_kg == quad_params["mass"]
    assert vehicle.arm_length_m == pytest.approx(0.17, rel=1e-9)
    assert vehicle.arm_angle_rad == pytest.approx(math.pi / 4)
    assert vehicle.rotor_thrust_max_n == pytest.approx(5.57e-6 * 1500**2)
    again = to_rotorpy(vehicle, extras)
    for key in (
        "mass",
        "Ixx",
        "Iyy",
        "Izz",
        "Ixy",
        "Ixz",
        "Iyz",
        "k_eta",
        "k_m",
        "tau_m",
        "k_d",
        "k_z",
        "k_h",
        "c_Dx",
        "c_Dy",
        "c_Dz",
        "rotor_speed_min",
        "rotor_speed_max",
    ):
        assert again[key] == pytest.approx(quad_params[key], rel=1e-12, abs=1e-15), key
    arms = [np.linalg.norm(r[:2]) for r in again["rotor_pos"].values()]
    np.testing.assert_allclose(arms, 0.17, rtol=1e-9)


@pytest.mark.parametrize("name", ["iris", "hummingbird"])
def test_rotorpy_allocation_is_our_mixer(name: str) -> None:
    from rotorpy.vehicles.multirotor import Multirotor

    af = airframe(name)
    ours = to_rotorpy(af.vehicle)  # our rotor order
    np.testing.assert_allclose(
        Multirotor(ours).f_to_TM, mixer_matrix(af.vehicle).numpy(), atol=1e-15
    )


def test_unmappable_params_are_one_line_errors() -> None:
    p = to_rotorpy(VehicleParams())
    bad = dict(p, rotor_directions=np.array([1.0, 1.0, -1.0, -1.0]))
    with pytest.raises(ValueError, match="spin directions"):
        from_rotorpy(bad)
    with pytest.raises(ValueError, match="missing key"):
        from_rotorpy({k: v for k, v in p.items() if k != "k_eta"})
    with pytest.raises(ValueError, match="unknown"):
        airframe("crazyflie")
