"""The closed-loop controller (the module's packed hover path) flies the rebuilt module's
flights to the bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import Tensor

from impc.control.closed_loop import MPCController
from impc.control.cost import CostWeights
from impc.control.ilqr.numba_backend import PARALLEL_MIN_BATCH
from impc.control.mpc import MPC, MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import fly
from impc.sim.wind import WindKind

TRUTH = VehicleParams()
BELIEVED = TRUTH.scaled(1.5, 1.5)
GUST = Scenario(
    name="gust",
    duration_s=0.6,
    initial_euler_deg=(10.0, -5.0, 20.0),
    wind=WindSpec(kind=WindKind.STEP, speed_m_s=12.0, start_s=0.2, duration_s=0.3),
)
FIELDS = ("gt_state", "gyro_rad_s", "estimate", "control")


class ModuleController:
    """The reference: every call rebuilds the problem (an explicit Q skips the packed path)."""

    def __init__(self, vehicle: VehicleParams, config: MPCConfig | None = None) -> None:
        self.mpc = MPC(vehicle, config)
        self.mass_kg = torch.tensor(vehicle.mass_kg, dtype=torch.float64)
        self.inertia_kgm2 = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64)

    def reset(self, batch: int) -> None:
        self.mpc.reset()

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        Q = self.mpc.config.weights.stage_matrix(torch.float64)
        with torch.no_grad():
            x = x_est.to(torch.float64)
            return self.mpc(x, self.mass_kg, self.inertia_kgm2, Q=Q).first_action


@pytest.mark.parametrize(
    ("batch", "position_weight"), [(1, 0.0), (3, 0.0), (PARALLEL_MIN_BATCH, 0.0), (3, 5.0)]
)
def test_packed_flights_equal_the_module_flights_bit_for_bit(
    batch: int, position_weight: float
) -> None:
    """With a position weight the held position (written into the packed references each
    call) shapes every action; without one it does not."""
    cfg = MPCConfig(weights=CostWeights(position=position_weight))
    flights = [FlightSpec(GUST, 100 + i) for i in range(batch)]
    ours = fly(flights, MPCController(BELIEVED, cfg), TRUTH)
    ref = fly(flights, ModuleController(BELIEVED, cfg), TRUTH)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ours, f), getattr(ref, f), err_msg=f)
    assert float(np.abs(ours.control[:, :, 1:]).max()) > 0.01  # it had work to do


def test_a_controller_reused_across_batches_warm_starts_only_within_one() -> None:
    ctl, ref = MPCController(BELIEVED), ModuleController(BELIEVED)
    for flights in ([FlightSpec(GUST, 1), FlightSpec(GUST, 2)], [FlightSpec(GUST, 3)],
                    [FlightSpec(GUST, 4), FlightSpec(GUST, 5)]):  # fmt: skip
        a, b = fly(flights, ctl, TRUTH), fly(flights, ref, TRUTH)
        np.testing.assert_array_equal(a.control, b.control)


def test_a_change_of_batch_size_without_reset_repacks() -> None:
    ctl, ref = MPCController(BELIEVED), ModuleController(BELIEVED)
    x = torch.zeros(2, 12, dtype=torch.float64)
    x[:, 3] = torch.tensor([0.1, -0.2])
    for xs in (x, x, x[:1], x[:1], x, x):
        torch.testing.assert_close(ctl(0.0, xs), ref(0.0, xs), rtol=0, atol=0)


def test_a_non_finite_estimate_is_refused_on_the_packed_path() -> None:
    ctl = MPCController(BELIEVED)
    x = torch.zeros(1, 12, dtype=torch.float64)
    ctl(0.0, x)
    x[0, 4] = float("nan")
    with pytest.raises(ValueError, match="x_init: contains non-finite values"):
        ctl(0.02, x)


def test_the_torch_backend_is_flown_through_the_module() -> None:
    cfg = MPCConfig(backend="torch")
    flights = [FlightSpec(GUST.model_copy(update={"duration_s": 0.1}), 1)]
    ours = fly(flights, MPCController(BELIEVED, cfg), TRUTH)
    ref = fly(flights, ModuleController(BELIEVED, cfg), TRUTH)
    np.testing.assert_array_equal(ours.control, ref.control)
