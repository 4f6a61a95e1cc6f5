"""Our vehicle description mapped to a RotorPy ``quad_params`` dictionary, and back.

RotorPy (UPenn, PyPI ``rotorpy``) parameterises a multirotor by its rigid body, rotor hub
positions and spin directions, rotor speed limits, thrust and yaw-moment coefficients
(``k_eta``, ``k_m``: N and N·m per (rad/s)²), a first-order motor lag ``tau_m`` and its
aerodynamic terms (parasitic body drag ``c_D*``, rotor drag ``k_d``/``k_z``, translational
lift ``k_h``, flapping ``k_flap``). :class:`~impc.dynamics.vehicle.VehicleParams` carries
the rigid body, a symmetric X layout, per-rotor thrust limits and the yaw-moment coefficient
(``k_m / k_eta``, m); what it lacks (rotor constants, motor lag, aerodynamics) is
:class:`RotorPyExtras`.

Rotor order and spin follow our mixer (PX4 quad X: 0 front-right CCW, 1 rear-left CCW,
2 front-left CW, 3 rear-right CW). RotorPy's ``rotor_directions`` is the sign of each
rotor's yaw *reaction* torque, so a CCW rotor is −1. With this mapping RotorPy's own
allocation matrix (``f_to_TM``) equals our :func:`~impc.dynamics.mixer.mixer_matrix`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from impc.dynamics.mixer import rotor_positions_m
from impc.dynamics.vehicle import VehicleParams

ROTORPY_GRAVITY_M_S2 = 9.81
"""RotorPy's gravity (hard-coded in its ``Multirotor``); ours is 9.80665 m/s²."""

# Sign of each rotor's yaw reaction torque in our mixer's order (CCW rotors push back −z).
_REACTION_SIGN = (-1.0, -1.0, 1.0, 1.0)

IRIS_THRUST_COEFF_N_S2 = 5.84e-6
"""PX4 Gazebo ``iris.sdf`` motorConstant, N/(rad/s)²."""


@dataclass(frozen=True)
class RotorPyExtras:
    """What RotorPy needs beyond :class:`VehicleParams`.

    Defaults are the 3DR Iris of PX4's Gazebo ``iris.sdf`` where it states them, and the
    drag of our own wind model (``docs/SIMULATOR.md``) otherwise.

    Attributes:
        thrust_coeff_n_s2: ``k_eta``, thrust per rotor speed squared, N/(rad/s)² (sdf:
            motorConstant 5.84e-6).
        motor_time_constant_s: ``tau_m``, first-order lag of each rotor's speed, s (sdf:
            timeConstantUp 0.0125; RotorPy has one constant for up and down).
        rotor_radius_m: propeller radius, m (10" props: 0.127).
        rotor_hub_height_m: height of every rotor hub above the centre of mass, m (sdf: rotor
            poses at z = 0.023); the rotor drag acting there is RotorPy's gust pitch moment.
        body_drag_n_s2_m2: ``(c_Dx, c_Dy, c_Dz)`` parasitic drag, N/(m/s)²: our
            ``½ C_d ρ A`` = 0.049 kg/m on every axis (our wind model is isotropic).
        rotor_drag_kg_rad: ``k_d``, in-plane rotor drag (H force), N/(rad/s · m/s) (sdf:
            rotorDragCoefficient 8.06428e-5, the same law ``−ω k v⊥``).
        induced_inflow_kg_rad: ``k_z``, axial rotor drag; Gazebo has none: 0.
        translational_lift_kg_m: ``k_h``; Gazebo has none: 0.
        flapping_kg_m_rad: ``k_flap``, blade-flapping moment; Gazebo has none: 0.
        motor_noise_rad_s: ``motor_noise_std`` (used only by RotorPy's own ``step``).
    """

    thrust_coeff_n_s2: float = IRIS_THRUST_COEFF_N_S2
    motor_time_constant_s: float = 0.0125
    rotor_radius_m: float = 0.127
    rotor_hub_height_m: float = 0.023
    body_drag_n_s2_m2: tuple[float, float, float] = (0.049, 0.049, 0.049)
    rotor_drag_kg_rad: float = 8.06428e-5
    induced_inflow_kg_rad: float = 0.0
    translational_lift_kg_m: float = 0.0
    flapping_kg_m_rad: float = 0.0
    motor_noise_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("thrust_coeff_n_s2", "motor_time_constant_s", "rotor_radius_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        others = (
            *self.body_drag_n_s2_m2,
            self.rotor_drag_kg_rad,
            self.induced_inflow_kg_rad,
            self.translational_lift_kg_m,
            self.flapping_kg_m_rad,
            self.motor_noise_rad_s,
        )
        if not math.isfinite(self.rotor_hub_height_m):
            raise ValueError(f"rotor_hub_height_m must be finite, got {self.rotor_hub_height_m}")
        if len(self.body_drag_n_s2_m2) != 3 or not all(math.isfinite(v) and v >= 0 for v in others):
            raise ValueError("RotorPy drag coefficients must be finite and >= 0")


def to_rotorpy(vehicle: VehicleParams, extras: RotorPyExtras | None = None) -> dict[str, Any]:
    """RotorPy ``quad_params`` for ``vehicle`` (rotors in our mixer's order).

    Rotor speed limits are ``√(f_lim / k_eta)``, so RotorPy's speed clipping saturates each
    rotor's thrust at our limits.
    """
    x = extras or RotorPyExtras()
    J = vehicle.inertia_kgm2
    k_eta = x.thrust_coeff_n_s2
    pos = {
        f"r{i + 1}": np.array([px, py, x.rotor_hub_height_m])
        for i, (px, py) in enumerate(rotor_positions_m(vehicle))
    }
    return {
        "mass": vehicle.mass_kg,
        "Ixx": J[0][0],
        "Iyy": J[1][1],
        "Izz": J[2][2],
        "Ixy": J[0][1],
        "Iyz": J[1][2],
        "Ixz": J[0][2],
        "num_rotors": 4,
        "rotor_radius": x.rotor_radius_m,
        "rotor_pos": pos,
        "rotor_directions": np.array(_REACTION_SIGN),
        "rI": np.zeros(3),
        "c_Dx": x.body_drag_n_s2_m2[0],
        "c_Dy": x.body_drag_n_s2_m2[1],
        "c_Dz": x.body_drag_n_s2_m2[2],
        "k_eta": k_eta,
        "k_m": vehicle.yaw_moment_coeff_m * k_eta,
        "k_d": x.rotor_drag_kg_rad,
        "k_z": x.induced_inflow_kg_rad,
        "k_h": x.translational_lift_kg_m,
        "k_flap": x.flapping_kg_m_rad,
        "tau_m": x.motor_time_constant_s,
        "rotor_speed_min": math.sqrt(vehicle.rotor_thrust_min_n / k_eta),
        "rotor_speed_max": math.sqrt(vehicle.rotor_thrust_max_n / k_eta),
        "motor_noise_std": x.motor_noise_rad_s,
    }


def from_rotorpy(params: dict[str, Any]) -> tuple[VehicleParams, RotorPyExtras]:
    """Our description of a RotorPy quadrotor: the inverse of :func:`to_rotorpy`.

    Raises:
        ValueError: not a planar, symmetric X quadrotor whose spin directions match our
            mixer's (front-right and rear-left CCW), or a missing key.
    """
    try:
        pos = np.array([np.asarray(p, dtype=np.float64) for p in params["rotor_pos"].values()])
        dirs = np.asarray(params["rotor_directions"], dtype=np.float64)
        k_eta, k_m = float(params["k_eta"]), float(params["k_m"])
        J = tuple(
            tuple(float(params[k]) for k in row)
            for row in (("Ixx", "Ixy", "Ixz"), ("Ixy", "Iyy", "Iyz"), ("Ixz", "Iyz", "Izz"))
        )
        mass = float(params["mass"])
        w_min, w_max = float(params["rotor_speed_min"]), float(params["rotor_speed_max"])
    except KeyError as exc:
        raise ValueError(f"RotorPy quad_params: missing key {exc}") from None
    if int(params.get("num_rotors", len(pos))) != 4 or pos.shape != (4, 3):
        raise ValueError("RotorPy quad_params: only quadrotors map to our vehicle")
    if np.ptp(pos[:, 2]) > 1e-12:
        raise ValueError("RotorPy quad_params: rotor hubs must lie at one height")
    arms = np.hypot(pos[:, 0], pos[:, 1])
    angles = np.arctan2(np.abs(pos[:, 1]), np.abs(pos[:, 0]))
    if np.ptp(arms) > 1e-9 * arms.max() or np.ptp(angles) > 1e-9:
        raise ValueError("RotorPy quad_params: rotors are not a symmetric X")
    for (px, py), d in zip(pos[:, :2], dirs, strict=True):
        ccw = (px > 0) != (py > 0)  # front-right and rear-left spin CCW in our mixer
        if d != (-1.0 if ccw else 1.0):
            raise ValueError("RotorPy quad_params: spin directions differ from our mixer's")
    vehicle = VehicleParams(
        mass_kg=mass,
        inertia_kgm2=J,
        arm_length_m=float(arms.mean()),
        arm_angle_rad=float(angles.mean()),
        rotor_thrust_min_n=k_eta * w_min**2,
        rotor_thrust_max_n=k_eta * w_max**2,
        yaw_moment_coeff_m=k_m / k_eta,
    )
    extras = RotorPyExtras(
        thrust_coeff_n_s2=k_eta,
        motor_time_constant_s=float(params["tau_m"]),
        rotor_radius_m=float(params.get("rotor_radius", RotorPyExtras.rotor_radius_m)),
        rotor_hub_height_m=float(pos[0, 2]),
        body_drag_n_s2_m2=(
            float(params.get("c_Dx", 0.0)),
            float(params.get("c_Dy", 0.0)),
            float(params.get("c_Dz", 0.0)),
        ),
        rotor_drag_kg_rad=float(params.get("k_d", 0.0)),
        induced_inflow_kg_rad=float(params.get("k_z", 0.0)),
        translational_lift_kg_m=float(params.get("k_h", 0.0)),
        flapping_kg_m_rad=float(params.get("k_flap", 0.0)),
        motor_noise_rad_s=float(params.get("motor_noise_std", 0.0)),
    )
    return vehicle, extras


@dataclass(frozen=True)
class Airframe:
    """A vehicle flown in RotorPy: our description (the truth the MPC's guess derives from)
    and the RotorPy parameters it is simulated with."""

    name: str
    vehicle: VehicleParams
    quad_params: dict[str, Any]


AIRFRAMES = ("iris", "hummingbird")


def airframe(name: str, ours: str = "iris", vehicle: VehicleParams | None = None) -> Airframe:
    """``ours`` (our vehicle ``vehicle``, default the Iris, mapped) or ``hummingbird``
    (RotorPy's own AscTec Hummingbird).

    Our vehicle keeps the Iris's :class:`RotorPyExtras`, except a non-zero
    ``motor_time_constant_s``, which replaces RotorPy's ``tau_m`` (RotorPy always lags its
    rotors: at 0 it keeps the Iris sdf's 0.0125 s). RotorPy has no control delay: a vehicle
    with one is refused.
    """
    if name == ours:
        vehicle = VehicleParams() if vehicle is None else vehicle
        if vehicle.control_delay_s != 0.0:
            raise ValueError(f"airframe {name!r}: the RotorPy plant models no control delay")
        extras = None
        if vehicle.motor_time_constant_s != 0.0:
            extras = RotorPyExtras(motor_time_constant_s=vehicle.motor_time_constant_s)
        return Airframe(name, vehicle, to_rotorpy(vehicle, extras))
    if name == "hummingbird":
        from rotorpy.vehicles.hummingbird_params import quad_params

        params = dict(quad_params)
        return Airframe(name, from_rotorpy(params)[0], params)
    raise ValueError(f"airframe: unknown {name!r} (known: {', '.join(AIRFRAMES)})")


__all__ = [
    "AIRFRAMES",
    "IRIS_THRUST_COEFF_N_S2",
    "ROTORPY_GRAVITY_M_S2",
    "Airframe",
    "RotorPyExtras",
    "airframe",
    "from_rotorpy",
    "to_rotorpy",
]
