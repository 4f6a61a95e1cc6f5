"""Fixtures of the real-log tests.

``truth_flight``: a known-truth flight for the twin tests. Our simulator flies a small
quadrotor (0.6 kg, 0.3x the Iris's inertia, 15 ms motor lag, 8 ms control delay) under an
attitude PD plus a random-step excitation, and logs PX4-style normalised setpoints (through
the PX4 allocation scales the identification assumes) and the IMU as a ROS 2 bag of the
schema's topics, which ``ingest`` (kind ros2) reads back.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from impc.dynamics.vehicle import VehicleParams
from impc.ingest.convert import ingest_source
from impc.ingest.sources import QualityConfig, SourceConfig
from impc.io.flight import FlightLog, ImuSeries, WrenchSeries
from impc.io.writer import write_flight
from impc.reallog.twin.geometry import normalised_allocation, vehicle_geometry, wrench_per_unit
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario
from impc.sim.simulator import Simulator

IRIS_J = (0.029125, 0.029125, 0.055225)
TRUTH = VehicleParams(
    mass_kg=0.6,
    inertia_kgm2=tuple(
        tuple(0.3 * IRIS_J[i] if i == j else 0.0 for j in range(3)) for i in range(3)
    ),
    arm_length_m=0.15,
    arm_angle_rad=math.pi / 4,
    rotor_thrust_min_n=0.0,
    rotor_thrust_max_n=0.6 * 9.80665 / 2.0,  # hover at half throttle
    yaw_moment_coeff_m=0.05,
    motor_time_constant_s=0.015,
    control_delay_s=0.008,
)
RATE_HZ = 250.0
CLOCK0_NS = 1_000_000_000


def truth_gains() -> tuple[float, np.ndarray]:
    """The true g_T (m/s² per unit) and g_τ (rad/s² per unit, per axis)."""
    D = np.diag(wrench_per_unit(vehicle_geometry(TRUTH, "truth")))
    f_max = TRUTH.rotor_thrust_max_n
    J = np.diag(np.asarray(TRUTH.inertia_kgm2))
    return f_max * D[0] / TRUTH.mass_kg, f_max * D[1:] / J


def write_vehicle_file(path: Path) -> Path:
    """The truth as a vehicle file (what the user would measure: geometry and mass)."""
    doc = {"name": "small_quad", "airframe": TRUTH.model_dump(mode="json"),
           "imu": {"preset": "epson_g365"}}  # fmt: skip
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def fly_truth(duration_s: float = 8.0, seed: int = 3) -> tuple[np.ndarray, ...]:
    """Fly; return (t_ns, gyro, accel) of the IMU and (t_ns, v) of the normalised setpoints."""
    cfg = SimConfig(imu_rate_hz=RATE_HZ, control_rate_hz=RATE_HZ)
    sim = Simulator([FlightSpec(Scenario(name="twin", duration_s=duration_s), seed)], TRUTH, cfg)
    f_max = TRUTH.rotor_thrust_max_n
    scale = f_max * np.diag(wrench_per_unit(vehicle_geometry(TRUTH, "truth")))
    J = np.diag(np.asarray(TRUTH.inertia_kgm2))
    rng = np.random.default_rng(seed)
    amp = np.array([2.0, 18.0, 18.0, 5.0])  # m/s², rad/s² of the excitation steps
    exc, v_log = np.zeros(4), []
    while not sim.done:
        if rng.random() < 0.12:  # a new random level every ~33 ms on average
            exc = amp * rng.uniform(-1.0, 1.0, 4)
        s = sim.state[0]
        q, w, vz = s[6:10], s[10:13], s[5]
        e = 2.0 * math.copysign(1.0, q[0]) * q[1:4]  # small-angle attitude error (body)
        alpha = -60.0 * e - 12.0 * w + exc[1:]
        tilt = max(1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2), 0.5)
        thrust = TRUTH.mass_kg * (9.80665 - 1.5 * vz + exc[0]) / tilt
        wrench = np.concatenate(([thrust], J * alpha))
        v = wrench / scale
        sim.step(v[None, :] * scale)
        v_log.append(v)
    res = sim.result()
    assert not res.lost[0]
    motors = np.array(v_log) @ normalised_allocation(vehicle_geometry(TRUTH, "truth")).T
    assert ((motors > 0.02) & (motors < 0.98)).all(-1).mean() > 0.9  # mostly unsaturated
    return res.t_imu_ns, res.gyro_rad_s[0], res.accel_m_s2[0], res.t_ctrl_ns, np.array(v_log)


def ingested_truth_flight(tmp: Path, duration_s: float = 8.0) -> Path:
    """Fly, write the ROS 2 bag, ingest it (kind ros2), write the ingested flight folder."""
    t_imu, gyro, accel, t_ctrl, v = fly_truth(duration_s)
    t_imu, t_ctrl = t_imu + CLOCK0_NS, t_ctrl + CLOCK0_NS  # a source clock (stamps > 0)
    zeros = np.zeros((len(v), 2))
    log = FlightLog(
        imu=ImuSeries(t_imu, gyro, accel),
        control=WrenchSeries(t_ctrl, np.concatenate((zeros, v[:, :1]), -1), v[:, 1:].copy()),
        metadata={"vehicle": "small_quad (a twin test)"},
    )
    bag = tmp / "bag"
    write_flight(bag, log)
    src = SourceConfig(
        name="small_quad", file=bag, kind="ros2", topics={"/imu": "/imu", "/control": "/control"}
    )
    out = tmp / "real" / "small_quad"
    write_flight(out, ingest_source(src, bag, QualityConfig()))
    return out


@pytest.fixture(scope="session")
def truth_flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The ingested known-truth flight folder, its vehicle file and the true numbers."""
    tmp = tmp_path_factory.mktemp("twin_truth")
    g_t, g_tau = truth_gains()
    return {
        "flight": ingested_truth_flight(tmp),
        "vehicle_file": write_vehicle_file(tmp / "small_quad.yaml"),
        "vehicle": TRUTH,
        "thrust_gain_m_s2": g_t,
        "torque_gain_rad_s2": g_tau,
    }
