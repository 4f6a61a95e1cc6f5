"""Regression: replay training moves mass and inertia from ±50 % to within 5 % (small data)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from impc.control.pd import PDAttitudeController
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.config import LossConfig
from impc.imperative.dataset import StepData, build_steps
from impc.imperative.objectives import supervised_loss
from impc.imperative.run_memo import RunMemo
from impc.imperative.state import make_state
from impc.imperative.trainer import (
    TrainerConfig,
    attitude_rmse_rad,
    batch_loss,
    corrected_imu,
    train,
)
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
    state = train(tilt_flights, cfg)
    last = state.curves[-1]
    first = state.curves[0]
    assert abs(first["mass_err"]) > 0.4
    assert abs(last["mass_err"]) < 0.05
    for a in "xyz":
        assert abs(last[f"J{a}{a}_err"]) < 0.05, last


def test_batch_denoises_only_its_periods(tilt_flights: StepData) -> None:
    """With a batch, the network runs on the batch's periods only: there the same samples
    and the same gradients as the whole-flight network, elsewhere the raw samples."""
    state = make_state(TrainerConfig(variant="imu_plus", iterations=1))
    net = state.denoiser
    assert net is not None
    with torch.no_grad():
        net.decoder[-1].weight.normal_(std=0.3, generator=torch.Generator().manual_seed(3))
    data = tilt_flights
    batch = data.subset(torch.arange(0, data.n_steps, 3))
    rest = data.subset(torch.arange(1, data.n_steps, 3))
    full, part = corrected_imu(state, data), corrected_imu(state, data, batch)
    correction = float((batch.window(full) - batch.window(data.imu)).abs().max())
    assert correction > 1e-4
    # float32 network: a row's rounding may depend on how many rows go through at once
    assert torch.allclose(batch.window(part), batch.window(full), rtol=0, atol=1e-6 * correction)
    assert torch.equal(rest.window(part), rest.window(data.imu))
    weights = list(net.parameters())
    g_full = torch.autograd.grad(supervised_loss(batch, full, LossConfig()).mean(), weights)
    g_part = torch.autograd.grad(supervised_loss(batch, part, LossConfig()).mean(), weights)
    for a, b in zip(g_part, g_full, strict=True):  # float32 sums over other row counts
        assert float((a - b).norm()) <= 1e-4 * float(b.norm()), float((a - b).norm() / b.norm())


def test_the_window_memo_belongs_to_the_run_not_the_network(tilt_flights: StepData) -> None:
    """train() keeps the whole-flight windows for its iterations only: afterwards the network
    holds its weights and buffers and nothing else; with and without the run's memo a loss
    and its gradients are the same bytes."""
    cfg = TrainerConfig(variant="impc", iterations=2, network_steps_per_batch=64)
    state = train(tilt_flights, cfg)
    net = state.denoiser
    assert net is not None
    held = {k: v for k, v in vars(net).items() if k not in ("_parameters", "_buffers", "_modules")}
    assert not [k for k, v in held.items() if isinstance(v, torch.Tensor | tuple | RunMemo)]
    window_bytes = tilt_flights.imu.shape[0] * tilt_flights.imu.shape[1] * 6 * 10 * 4
    state_bytes = sum(t.numel() * t.element_size() for t in net.state_dict().values())
    assert state_bytes < window_bytes  # ~22 k weights vs the flights' windows
    grads = []
    for memo in (None, RunMemo(tilt_flights)):
        run = make_state(cfg)
        run.generator.manual_seed(5)
        loss, _ = batch_loss(cfg, run, tilt_flights, None, memo=memo)
        assert run.denoiser is not None
        grads.append([loss.detach(), *torch.autograd.grad(loss, list(run.denoiser.parameters()))])
    assert all(torch.equal(a, b) for a, b in zip(*grads, strict=True))
    assert float(grads[0][-1].abs().max()) > 0  # the supervision reaches the network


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
