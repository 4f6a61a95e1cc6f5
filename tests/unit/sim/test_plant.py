"""The Plant protocol: both plants satisfy it, and the one loop flies each as before."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from impc.control.closed_loop import MPCController
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec, ImuSource, SimConfig
from impc.sim.loop import fly_plant
from impc.sim.plant import Plant, SimResult
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import RigidBodyPlant, Simulator, fly, rigid_body_plant
from impc.sim.wind import WindKind

GUST = Scenario(
    name="gust",
    duration_s=0.3,
    initial_euler_deg=(5.0, -5.0, 10.0),
    wind=WindSpec(kind=WindKind.STEP, speed_m_s=8.0, start_s=0.1, duration_s=0.2),
)
TIPPED = Scenario(name="tipped", duration_s=0.3, initial_euler_deg=(70.0, 0.0, 0.0))  # lost
FLIGHTS = [FlightSpec(GUST, 1), FlightSpec(TIPPED, 2)]
FIELDS = ("gt_state", "gyro_rad_s", "accel_m_s2", "estimate", "control", "disturbance")

# Σ|x| of each field of these flights, produced by the code before the one loop (commit
# 12eb7b3: Simulator.fly and rotorpy_plant.fly_rotorpy, each with its own loop). On the
# machine that recorded them the new loop gives every field bit for bit (sha256).
BEFORE = {
    "ours": {
        "gt_state": 1623.1087341204911, "gyro_rad_s": 185.72512624181013,
        "accel_m_s2": 863.1793150215749, "estimate": 393.20135842606396,
        "control": 509.7188970247203, "disturbance": 146.9259824555764,
    },
    "rotorpy": {
        "gt_state": 1935.4672627083132, "gyro_rad_s": 496.84124741626067,
        "accel_m_s2": 2528.7728880624436, "estimate": 189.57967881764017,
        "control": 158.27397647045797, "disturbance": 171.05819639992467,
    },
}  # fmt: skip


def _check_before(res: SimResult, name: str) -> None:
    for f in FIELDS:
        assert float(np.abs(getattr(res, f)).sum()) == pytest.approx(BEFORE[name][f], rel=1e-9), f
    assert res.lost.tolist() == [False, True]
    assert np.isnan(res.lost_time_s[0])
    assert res.lost_time_s[1] == 0.02


def test_our_plant_satisfies_the_protocol_and_flies_as_before() -> None:
    v = VehicleParams()
    plant: Plant = RigidBodyPlant(FLIGHTS, 0.3, v, SimConfig())
    assert isinstance(plant, Plant)
    assert not plant.logs_seen_estimate
    res = fly(FLIGHTS, MPCController(v.scaled(1.5, 1.5)), v)
    _check_before(res, "ours")
    again = fly_plant(FLIGHTS, rigid_body_plant(v, SimConfig()), MPCController(v.scaled(1.5, 1.5)))
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(res, f), getattr(again, f), err_msg=f)


def test_rotorpy_plant_satisfies_the_protocol_and_flies_as_before() -> None:
    pytest.importorskip("rotorpy")
    from impc.rotorpy.plant import RotorPyPlant, fly_rotorpy
    from impc.rotorpy.vehicle import airframe

    af = airframe("hummingbird")
    plant: Plant = RotorPyPlant(FLIGHTS, 0.3, af, SimConfig())
    assert isinstance(plant, Plant)
    assert plant.logs_seen_estimate
    res = fly_rotorpy(FLIGHTS, MPCController(af.vehicle), af, SimConfig(), imu=ImuSource.ROTORPY)
    _check_before(res, "rotorpy")
    # The one documented difference of the log: RotorPy's keeps what the controller saw.
    k_lost = round(0.02 * 50)
    assert np.all(res.estimate[1, k_lost:] == 0.0)


def test_the_loop_checks_the_batch_and_the_command() -> None:
    v = VehicleParams()
    with pytest.raises(ValueError, match="nothing to fly"):
        Simulator([], v)
    with pytest.raises(ValueError, match="one duration"):
        Simulator(
            [FlightSpec(GUST, 1), FlightSpec(GUST.model_copy(update={"duration_s": 1.0}), 1)], v
        )
    sim = Simulator(FLIGHTS, v)
    with pytest.raises(ValueError, match="wrench_cmd"):
        sim.step(np.zeros((3, 4)))


PROBE = """
import sys
import impc.evaluation.grid, impc.evaluation.sweep, impc.evaluation.variants
import impc.metrics.flight, impc.sim.loop, impc.sim.simulator
import impc.rotorpy.grid, impc.rotorpy.plant
import impc.stages.eval, impc.stages.eval_rotorpy, impc.stages.report_rotorpy
import impc.stages.simulate
print(",".join(sorted({m.split(".")[0] for m in sys.modules}
                      & {"rotorpy", "gymnasium", "stable_baselines3"})))
"""


def test_the_simulator_and_the_grid_load_no_optional_dependency() -> None:
    """rotorpy is imported only where RotorPy is flown; gymnasium and SB3 only by PPO."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=300, check=True).stdout.splitlines()  # fmt: skip
    assert out[-1] == ""


def test_rotorpy_flights_are_deterministic_and_record_like_our_simulator() -> None:
    pytest.importorskip("rotorpy")
    from impc.rotorpy.plant import fly_rotorpy
    from impc.rotorpy.vehicle import airframe

    af = airframe("hummingbird")
    sc = GUST.model_copy(update={"duration_s": 0.4})
    flights = [FlightSpec(sc, 1), FlightSpec(sc, 2)]
    runs = [
        fly_rotorpy(flights, MPCController(af.vehicle), af, SimConfig(), imu=src)
        for src in (ImuSource.ROTORPY, ImuSource.ROTORPY, ImuSource.EPSON)
    ]
    a, b, c = runs
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.gt_state.shape == (2, 81, 13)
    assert a.gyro_rad_s.shape == (2, 80, 3)
    assert a.estimate.shape == (2, 20, 12)
    assert a.control.shape == (2, 20, 4)
    assert not np.array_equal(a.gyro_rad_s[0], a.gyro_rad_s[1])  # each flight its own stream
    # Both IMUs measure the same truth with errors of the same size (level: +g on body z).
    assert np.abs(a.accel_m_s2[..., 2].mean() - c.accel_m_s2[..., 2].mean()) < 0.05
    # The step gust pushes along the heading while it blows: the aero force shows it.
    during = a.disturbance[:, 30:50, 0:3]
    assert np.linalg.norm(during, axis=-1).min() > 0.5
