"""Shared fixtures for the MPC tests."""

from __future__ import annotations

import math

import pytest
import torch

from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64


@pytest.fixture(scope="session")
def vehicle() -> VehicleParams:
    """Iris defaults."""
    return VehicleParams()


@pytest.fixture(scope="session")
def truth(vehicle: VehicleParams) -> tuple[torch.Tensor, torch.Tensor]:
    """True mass () and inertia (3, 3), float64."""
    return (
        torch.tensor(vehicle.mass_kg, dtype=F64),
        torch.tensor(vehicle.inertia_kgm2, dtype=F64),
    )


def tilted(deg: float, batch: int = 1) -> torch.Tensor:
    """(batch, 12) hover state with all three Euler angles at ``deg`` degrees."""
    x = torch.zeros(batch, 12, dtype=F64)
    x[:, 3:6] = math.radians(deg)
    return x


torch.set_num_threads(1)
