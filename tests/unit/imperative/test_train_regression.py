"""Regression: replay training moves mass and inertia from ±50 % to within 5 % (small data)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import torch

from impc.control.pd import PDAttitudeController
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.dataset import StepData, build_steps
from impc.imperative.trainer import TrainerConfig, attitude_rmse_rad, corrected_imu, train
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import load_scenarios
from impc.sim.simulator import fly

SCENARIOS = Path(__file__).parents[3] / "pipeline" / "scenarios"


@pytest.fixture(scope="module")
def tilt_flights() -> StepData:
    """Four 1.5 s tilt flights (noise on), flown by a PD controller believing the truth."""
    truth = VehicleParams()
    scs = load_scenarios(SCENARIOS, ["tilt_10", "tilt_15", "tilt_20", "impulse_10"])
    specs = [FlightSpec(sc.model_copy(update={"duration_s": 1.5}), 100 + i) for i, sc in
             enumerate(scs)]  # fmt: skip
    res = fly(specs, PDAttitudeController(truth), truth, SimConfig())
    meta = {"vehicle": {"mass_kg": truth.mass_kg, "inertia_kgm2": truth.inertia_kgm2}}
    return build_steps(
        [flight_log(res, i, meta) for i in range(4)], [s.scenario.name for s in specs]
    )


@pytest.mark.parametrize("factor", [1.5, 0.5])
def test_replay_recovers_parameters(tilt_flights: StepData, factor: float) -> None:
    torch.set_num_threads(1)
    cfg = TrainerConfig(
        variant="mpc_plus", objective="replay", iterations=150, initial_mass_factor=factor,
        initial_inertia_factor=factor,
    )  # fmt: skip
    t0 = time.perf_counter()
    state = train(tilt_flights, cfg)
    elapsed = time.perf_counter() - t0
    last = state.curves[-1]
    first = state.curves[0]
    assert abs(first["mass_err"]) > 0.4
    assert abs(last["mass_err"]) < 0.05
    for a in "xyz":
        assert abs(last[f"J{a}{a}_err"]) < 0.05, last
    assert elapsed < 60.0


@pytest.mark.slow
def test_impc_decoupled_meets_bars(tilt_flights: StepData) -> None:
    """impc: θ within the issue's bars (1 % mass, 2 % inertia) and the denoised attitude
    beats the classic integrator on held-out flights (other seeds, same IMU unit)."""
    torch.set_num_threads(1)
    truth = VehicleParams()
    scs = load_scenarios(SCENARIOS, ["tilt_15", "impulse_10"])
    specs = [FlightSpec(sc.model_copy(update={"duration_s": 1.5}), 200 + i) for i, sc in
             enumerate(scs)]  # fmt: skip
    res = fly(specs, PDAttitudeController(truth), truth, SimConfig())
    held = build_steps([flight_log(res, i, {}) for i in range(2)], ["h0", "h1"])
    cfg = TrainerConfig(variant="impc", iterations=150)
    state = train(tilt_flights, cfg)
    last = state.curves[-1]
    assert abs(last["mass_err"]) < 0.01
    for a in "xyz":
        assert abs(last[f"J{a}{a}_err"]) < 0.02, last
    ratio = attitude_rmse_rad(held, corrected_imu(state, held)) / attitude_rmse_rad(held, held.imu)
    assert ratio < 1.0
