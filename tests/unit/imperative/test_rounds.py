"""On-policy rounds and the bi-level gradients they rely on (impc.imperative.rounds, objectives).

The claims in docs/TRAINING.md tested here with numbers:
* at the flown parameters the re-solved MPC action is the logged one, so the first-order
  bi-level gradient equals the replay gradient;
* the exact (implicit) bi-level gradient w.r.t. the mass nearly vanishes (the MPC's thrust
  reference is m g), so the exact objective cannot identify the mass;
* rounds of one iteration (the paper's online scheme) move mass and inertia to the truth.
"""

from __future__ import annotations

import pytest
import torch

from impc.control.mpc import MPC, MPCConfig
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.objectives import (
    LossConfig,
    bilevel_prediction,
    imu_next,
    replay_prediction,
    step_loss,
)
from impc.imperative.rounds import (
    RoundsConfig,
    fly_steps,
    round_seeds,
    rounds_trainer,
    train_rounds,
)
from impc.imperative.trainer import TrainerConfig, TrainState
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario

TRUTH = VehicleParams()
TILT = Scenario(name="tilt", duration_s=1.0, initial_euler_deg=(15.0, -15.0, 10.0))
HOVER = Scenario(name="hover", duration_s=1.0)


@pytest.fixture(scope="module")
def grads() -> dict[str, torch.Tensor]:
    """d(mean U)/d(log m, log-Cholesky diagonal) at the +50 % belief the flights were flown
    with, for replay, first-order and exact bi-level."""
    believed = TRUTH.scaled(1.5, 1.5)
    specs = [FlightSpec(TILT, 3), FlightSpec(TILT, 4)]
    data = fly_steps(specs, believed, TRUTH, mpc_config=MPCConfig())
    mpc = MPC(TRUTH, MPCConfig(warm_start=False))
    out = {}
    for name in ("replay", "first_order", "implicit"):
        params = RigidBodyParams(believed.mass_kg, believed.inertia_kgm2)
        if name == "replay":
            x_pred = replay_prediction(data.estimate, data.control, params, data.dt_ctrl_s)
        else:
            x_pred = bilevel_prediction(data.estimate, params, mpc, name)  # type: ignore[arg-type]
        x_meas = imu_next(data, data.estimate, data.imu)
        step_loss(x_meas, x_pred, LossConfig(robust="squared")).mean().backward()  # type: ignore[no-untyped-call]
        assert params.log_mass.grad is not None
        assert params.log_chol_diag.grad is not None
        out[name] = torch.cat([params.log_mass.grad.reshape(1), params.log_chol_diag.grad])
    return out


def test_first_order_gradient_at_flown_parameters_is_the_replay_gradient(
    grads: dict[str, torch.Tensor],
) -> None:
    rel = (grads["first_order"] - grads["replay"]).abs() / grads["replay"].abs()
    assert float(rel.max()) < 1e-3, grads


def test_exact_bilevel_mass_gradient_points_away_from_the_truth(
    grads: dict[str, torch.Tensor],
) -> None:
    # from +50 %, descending replay's gradient lowers the mass; the exact bi-level one raises it
    assert float(grads["replay"][0]) > 0
    assert float(grads["implicit"][0]) < 0
    assert abs(float(grads["implicit"][0])) < abs(float(grads["replay"][0]))


def test_round_seeds_are_deterministic_and_disjoint() -> None:
    a, b = round_seeds(5, 0, 8), round_seeds(5, 1, 8)
    assert a == round_seeds(5, 0, 8)
    assert not set(a) & set(b)


def test_rounds_share_one_schedule() -> None:
    cfg = RoundsConfig(rounds=7, iterations_per_round=3, scenarios=["tilt", "hover"])
    assert rounds_trainer(cfg, TrainerConfig(iterations=5)).iterations == 21


@pytest.mark.parametrize("factor", [1.5, 0.5])
def test_online_rounds_fly_the_learned_belief_and_find_the_mass(factor: float) -> None:
    # 1-s flights identify the mass in 25 rounds; the inertia needs the stage's 5-s flights
    # and 120 rounds (docs/TRAINING.md), too slow for a unit test
    cfg = RoundsConfig(rounds=25, iterations_per_round=1, scenarios=["tilt", "hover"],
                       flights_per_scenario=1, seed=3)  # fmt: skip
    trainer = TrainerConfig(
        variant="mpc_plus", objective="bilevel", bilevel_gradient="first_order",
        lr_params=0.1, initial_mass_factor=factor, initial_inertia_factor=factor,
        loss=LossConfig(robust="cauchy"),
    )  # fmt: skip
    flown: list[float] = []
    learned: list[float] = []

    def hook(r: int, vehicle: VehicleParams, state: TrainState) -> None:
        flown.append(vehicle.mass_kg)
        learned.append(float(state.params()[0].detach()))

    state = train_rounds(cfg, trainer, [TILT, HOVER], TRUTH, on_round=hook)
    assert len(flown) == 25
    assert flown[0] == pytest.approx(TRUTH.mass_kg * factor)
    assert flown[1:] == pytest.approx(learned[:-1], rel=1e-12)  # each round flies the last belief
    assert state.iteration == 25
    m_err = float(state.params()[0].detach()) / TRUTH.mass_kg - 1
    assert abs(m_err) < 0.03  # measured -1.2 % (+50 %), +0.3 % (-50 %)
