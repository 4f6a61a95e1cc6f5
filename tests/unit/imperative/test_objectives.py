"""Objective numbers: replay ~0 at the truth on noise-free logs, larger at the guess."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch import Tensor

from impc.control.pd import PDAttitudeController
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.dataset import StepData, build_steps
from impc.imperative.denoiser import DenoiserConfig
from impc.imperative.objectives import (
    LossConfig,
    imu_next,
    imu_states,
    replay_prediction,
    residuals,
    robust,
    step_loss,
    supervised_loss,
)
from impc.imperative.trainer import TrainerConfig, batch_loss, make_state
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import load_scenarios
from impc.sim.simulator import fly

SCENARIOS = Path(__file__).parents[3] / "pipeline" / "scenarios"


def _data(noise_free: bool) -> StepData:
    truth = VehicleParams()
    scs = load_scenarios(SCENARIOS, ["tilt_10", "tilt_20"])
    specs = [FlightSpec(sc.model_copy(update={"duration_s": 1.0}), 7 + i) for i, sc in
             enumerate(scs)]  # fmt: skip
    res = fly(specs, PDAttitudeController(truth), truth, SimConfig(noise_free=noise_free))
    meta = {"vehicle": {"mass_kg": truth.mass_kg, "inertia_kgm2": truth.inertia_kgm2}}
    logs = [flight_log(res, i, meta) for i in range(len(specs))]
    return build_steps(logs, ["a", "b"])


@pytest.fixture(scope="module")
def clean() -> StepData:
    return _data(noise_free=True)


def test_dataset_shapes_and_alignment(clean: StepData) -> None:
    assert clean.n_steps == 2 * 49
    assert clean.sample_index.shape == (clean.n_steps, 4)
    assert clean.dt_ctrl_s == pytest.approx(0.02)
    assert clean.dt_imu_s == pytest.approx(0.005)
    # chaining the raw IMU reproduces the logged classic estimate; one step too
    assert torch.allclose(imu_states(clean, clean.imu), clean.estimate, atol=1e-9)
    assert torch.allclose(imu_next(clean, clean.estimate, clean.imu), clean.estimate_next,
                          atol=1e-9)  # fmt: skip
    assert clean.true_vehicle() == VehicleParams()


def test_replay_is_near_zero_at_truth_and_larger_at_guess(clean: StepData) -> None:
    x_meas = imu_next(clean, clean.estimate, clean.imu)
    cfg = LossConfig(robust="squared")
    losses = {}
    for f in (1.0, 1.5, 0.5):
        p = RigidBodyParams.from_vehicle(VehicleParams().scaled(f, f))
        x_pred = replay_prediction(clean.estimate, clean.control, p, clean.dt_ctrl_s)
        losses[f] = float(step_loss(x_meas, x_pred, cfg).mean().detach())
    # noise-free: what remains is the air drag the model lacks (and the IMU scheme's ZOH)
    rate = residuals(x_meas, replay_prediction(clean.estimate, clean.control,
                     RigidBodyParams.from_vehicle(VehicleParams()), 0.02))["rate"]  # fmt: skip
    assert float(rate.abs().max()) < 2e-3
    assert losses[1.5] > 20 * losses[1.0]
    assert losses[0.5] > 50 * losses[1.0]


def test_replay_gradient_points_to_truth(clean: StepData) -> None:
    x_meas = imu_next(clean, clean.estimate, clean.imu)
    p = RigidBodyParams.from_vehicle(VehicleParams().scaled(1.2, 1.2))
    step_loss(x_meas, replay_prediction(clean.estimate, clean.control, p, 0.02),
              LossConfig()).mean().backward()  # type: ignore[no-untyped-call]  # fmt: skip
    assert p.log_mass.grad is not None
    assert float(p.log_mass.grad) > 0
    assert p.log_chol_diag.grad is not None
    assert bool((p.log_chol_diag.grad > 0).all())


def test_supervised_loss_zero_for_truth_increments(clean: StepData) -> None:
    loss = supervised_loss(clean, clean.imu, LossConfig(robust="squared"))
    assert loss.shape == (clean.n_steps,)
    biased = clean.imu.clone()
    biased[..., 0] += 0.05  # 0.05 rad/s: 1e-3 rad per period, w·e = 10
    worse = float(supervised_loss(clean, biased, LossConfig(robust="squared")).mean())
    assert worse > 5 * float(loss.mean())
    assert worse == pytest.approx(100.0 + float(loss.mean()), rel=0.2)
    # the supervision's ρ is its own (squared by default), not the replay's Cauchy
    cauchy = LossConfig(robust="cauchy")
    assert cauchy.supervised_robust == "squared"
    assert float(supervised_loss(clean, biased, cauchy).mean()) == pytest.approx(worse)
    cs = float(supervised_loss(clean, biased, LossConfig(supervised_robust="cauchy")).mean())
    assert cs < 0.2 * worse  # 2·log(1 + 25) ≈ 6.5 per step instead of 100


def _grads(cfg: TrainerConfig, data: StepData, it: int) -> tuple[Tensor, Tensor, float]:
    state = make_state(cfg)
    assert state.denoiser is not None
    with torch.no_grad():  # a non-trivial network: its corrections reach the samples
        last = state.denoiser.decoder[-1]
        assert isinstance(last, torch.nn.Linear)
        last.bias.fill_(0.3)
    loss, _ = batch_loss(cfg, state, data, None, iteration=it)
    loss.backward()  # type: ignore[no-untyped-call]
    g = state.params.log_chol_diag.grad
    assert g is not None
    gn = torch.cat([torch.zeros(1, dtype=torch.float64)] + [
        p.grad.flatten() for p in state.denoiser.parameters() if p.grad is not None])  # fmt: skip
    return g.clone(), gn, float(loss)


def test_impc_decoupled_keeps_network_out_of_parameter_path(clean: StepData) -> None:
    small = DenoiserConfig(window=2, encoder_width=4, decoder_width=4)
    base = {"variant": "impc", "supervised_weight": 0.0, "iterations": 10, "denoiser": small}
    dec = TrainerConfig.model_validate(base | {"consistency_weight": 1.0})
    g_dec, gn_before, _ = _grads(dec, clean, it=0)  # before consistency_start: no network term
    g_mpc = _grads_mpc(clean)
    assert torch.allclose(g_dec, g_mpc, rtol=1e-12, atol=0)  # θ: exactly mpc_plus's residual
    assert float(gn_before.abs().max()) == 0.0
    g_dec5, gn_after, _ = _grads(dec, clean, it=5)  # consistency on: network gets gradient
    assert torch.allclose(g_dec5, g_mpc, rtol=1e-12, atol=0)  # θ detached there
    assert float(gn_after.abs().max()) > 0.0
    joint = TrainerConfig.model_validate(base | {"impc_coupling": "joint"})
    g_joint, gn_joint, _ = _grads(joint, clean, it=0)
    assert not torch.allclose(g_joint, g_mpc, rtol=1e-6)  # the network's samples reach θ
    assert float(gn_joint.abs().max()) > 0.0


def _grads_mpc(data: StepData) -> Tensor:
    state = make_state(TrainerConfig(variant="mpc_plus"))
    loss, _ = batch_loss(TrainerConfig(variant="mpc_plus"), state, data, None)
    loss.backward()  # type: ignore[no-untyped-call]
    g = state.params.log_chol_diag.grad
    assert g is not None
    return g.clone()


def test_robust_functions() -> None:
    r = torch.tensor([0.0, 1.0, 10.0], dtype=torch.float64)
    assert robust(r, "l2", 2.0).tolist() == [0.0, 1.0, 10.0]
    assert robust(r, "squared", 2.0).tolist() == [0.0, 1.0, 100.0]
    assert robust(r, "huber", 2.0).tolist() == [0.0, 0.5, 18.0]
    c = robust(r, "cauchy", 2.0)
    assert c[2] == pytest.approx(2.0 * torch.log1p(torch.tensor(25.0)).item())
