"""Learnable parameters stay physical; the mixer round-trips; bad vehicles are rejected."""

from __future__ import annotations

import math

import pytest
import torch

from impc.dynamics.mixer import Mixer, mixer_matrix
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.vehicle import VehicleParams, diag_inertia


def test_params_start_at_the_given_values() -> None:
    v = VehicleParams()
    p = RigidBodyParams.from_vehicle(v)
    assert p.mass().item() == pytest.approx(1.5, rel=1e-14)
    assert torch.allclose(p.inertia(), torch.tensor(v.inertia_kgm2, dtype=torch.float64))


def test_params_stay_physical_for_any_raw_values() -> None:
    p = RigidBodyParams(1.0, diag_inertia((0.02, 0.03, 0.05)))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for _ in range(50):
            for prm in p.parameters():
                prm.copy_(3.0 * torch.randn(prm.shape, generator=g, dtype=prm.dtype))
            J = p.inertia()
            assert p.mass().item() > 0
            assert torch.allclose(J, J.T)
            assert torch.linalg.eigvalsh(J).min().item() > 0


def test_params_reject_unphysical_input() -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        RigidBodyParams(-1.0, diag_inertia((0.02, 0.03, 0.05)))
    with pytest.raises(ValueError, match="positive definite"):
        RigidBodyParams(1.0, diag_inertia((0.02, -0.03, 0.05)))
    with pytest.raises(ValueError, match="symmetric"):
        RigidBodyParams(1.0, ((0.02, 0.01, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.05)))


def test_params_receive_gradients() -> None:
    p = RigidBodyParams(1.0, diag_inertia((0.02, 0.03, 0.05)))
    loss = (p.mass() - 2.0) ** 2 + (p.inertia() ** 2).sum()
    loss.backward()
    assert all(prm.grad is not None and torch.isfinite(prm.grad).all() for prm in p.parameters())
    assert p.log_mass.grad is not None
    assert p.log_mass.grad.item() < 0


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("mass_kg", -1.0, "mass_kg"),
        ("mass_kg", float("nan"), "mass_kg"),
        ("inertia_kgm2", diag_inertia((0.02, 0.0, 0.05)), "positive definite"),
        ("rotor_thrust_max_n", 3.0, "cannot lift"),
        ("arm_length_m", 0.0, "arm_length_m"),
    ],
)
def test_vehicle_rejects_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        VehicleParams(**{field: value})  # type: ignore[arg-type]


def test_mixer_round_trips_and_hover_is_symmetric() -> None:
    v = VehicleParams()
    mix = Mixer(v)
    f = 7.0 * torch.rand(100, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    assert torch.allclose(mix.to_rotors(mix.to_wrench(f)), f, atol=1e-12)
    hover = mix.to_rotors(torch.tensor([v.hover_thrust_n, 0.0, 0.0, 0.0], dtype=torch.float64))
    assert torch.allclose(hover, torch.full((4,), v.hover_thrust_n / 4, dtype=torch.float64))


def test_mixer_geometry() -> None:
    v = VehicleParams()
    M = mixer_matrix(v)
    # Front-right rotor (0) alone: positive thrust, rolls left-wing-up? In FLU a rotor at
    # y < 0 produces τ_x = y f < 0, at x > 0 produces τ_y = -x f < 0 (nose up is -τ_y).
    y0 = -v.arm_length_m * math.sin(v.arm_angle_rad)
    x0 = v.arm_length_m * math.cos(v.arm_angle_rad)
    assert M[1, 0].item() == pytest.approx(y0)
    assert M[2, 0].item() == pytest.approx(-x0)
    assert M[3].sum().item() == pytest.approx(0.0, abs=1e-15)  # yaw moments cancel


def test_saturation_clips_each_rotor() -> None:
    v = VehicleParams()
    mix = Mixer(v)
    big = torch.tensor([[40.0, 2.0, -1.0, 0.3], [1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    f = mix.to_rotors(mix.saturate(big))
    assert (f >= v.rotor_thrust_min_n - 1e-12).all()
    assert (f <= v.rotor_thrust_max_n + 1e-12).all()
    inside = torch.tensor([[v.hover_thrust_n, 0.1, -0.1, 0.01]], dtype=torch.float64)
    assert torch.allclose(mix.saturate(inside), inside, atol=1e-12)
