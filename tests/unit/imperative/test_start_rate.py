"""The Kalman start rate removes the closed-loop bias of the inertia learned from hover.

Hover flights are flown by IMU+MPC at the +50 % guess; the only torques are the
controller's reaction to noise, which includes the gyro noise of the sample it acted on.
Starting the replay from that sample biases every principal inertia by −20…−33 %; starting
from the Kalman rate (impc.imperative.start_rate) brings them within a few per cent, from +50 %
and from −50 % alike (docs/TRAINING.md).
"""

from __future__ import annotations

import pytest
import torch

from impc.control.mpc import MPC, MPCConfig
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.state import OMEGA
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.dataset import StepData
from impc.imperative.objectives import bilevel_prediction
from impc.imperative.rounds import fly_steps
from impc.imperative.start_rate import StartRateConfig, start_states
from impc.imperative.trainer import TrainerConfig, train
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario

TRUTH = VehicleParams()
HOVER = Scenario(name="hover", duration_s=5.0)


@pytest.fixture(scope="module")
def hover() -> StepData:
    flights = [FlightSpec(HOVER, 100 + i) for i in range(8)]
    return fly_steps(flights, TRUTH.scaled(1.5, 1.5), TRUTH, mpc_config=MPCConfig(horizon=20))


def _fit(data: StepData, kind: str, factor: float) -> list[float]:
    cfg = TrainerConfig.model_validate({
        "iterations": 300, "initial_mass_factor": factor, "initial_inertia_factor": factor,
        "start_rate": {"kind": kind}, "loss": {"robust": "cauchy"},
    })  # fmt: skip
    last = train(data, cfg).curves[-1]
    return [100 * last[k] for k in ("mass_err", "Jxx_err", "Jyy_err", "Jzz_err")]


@pytest.mark.parametrize("factor", [1.5, 0.5])
def test_kalman_start_identifies_the_inertia_from_hover(hover: StepData, factor: float) -> None:
    mass, *J = _fit(hover, "kalman", factor)
    assert abs(mass) < 1.0
    assert all(abs(j) < 4.0 for j in J), J  # measured: +1.1 / −2.3 / −2.8 %


def test_raw_sample_start_is_biased_low_on_hover(hover: StepData) -> None:
    _, *J = _fit(hover, "sample", 1.5)
    assert all(j < -15.0 for j in J), J  # measured: −22.7 / −24.6 / −32.5 %


def test_start_states_replace_only_the_rate(hover: StepData) -> None:
    J = torch.tensor(TRUTH.inertia_kgm2, dtype=torch.float64)
    x = hover.estimate
    same = start_states(hover, hover, x, hover.imu, J, StartRateConfig(kind="sample"))
    assert same is x
    xs = start_states(hover, hover, x, hover.imu, J, StartRateConfig())
    assert torch.equal(xs[:, :9], x[:, :9])
    first = hover.step == 0
    assert torch.equal(xs[first][:, OMEGA], x[first][:, OMEGA])
    # the filtered rate is closer to the truth than the gyro sample the controller saw
    # (per-flight mean removed: both carry the gyro's turn-on bias)
    assert hover.truth is not None

    def err(est: torch.Tensor) -> float:
        e = (est - hover.truth)[:, OMEGA][~first]  # type: ignore[index]
        f = hover.flight[~first]
        mean = torch.zeros(8, 3, dtype=e.dtype).index_add_(0, f, e)
        mean = mean / torch.bincount(f, minlength=8)[:, None]
        return float((e - mean[f]).pow(2).mean().sqrt())

    assert err(xs) < 0.8 * err(x)
    # a subset batch reads the same filtered rates as the whole data set
    idx = torch.arange(5, 400, 7)
    sub = hover.subset(idx)
    assert torch.equal(start_states(hover, sub, x[idx], hover.imu, J, StartRateConfig()), xs[idx])


def test_bilevel_start_state_defaults_to_the_solve_state(hover: StepData) -> None:
    params = RigidBodyParams(TRUTH.mass_kg, TRUTH.inertia_kgm2)
    mpc = MPC(TRUTH, MPCConfig(horizon=10, warm_start=False))
    x = hover.estimate[:16]
    a = bilevel_prediction(x, params, mpc, "implicit")
    b = bilevel_prediction(x, params, mpc, "implicit", x_start=x)
    assert torch.allclose(a, b, atol=1e-12, rtol=0.0)
