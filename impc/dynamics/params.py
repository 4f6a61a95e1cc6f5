"""Learnable rigid-body parameters with a physical parameterisation.

Mass is ``exp(log_mass)`` (always > 0). Inertia is ``L Lᵀ`` with ``L`` lower triangular and
a positive (exp-parameterised) diagonal: a Cholesky factor, so the inertia is symmetric
positive definite for every value of the raw parameters, and every SPD matrix is reachable.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from impc.dynamics.vehicle import VehicleParams

_TRIL = torch.tril_indices(3, 3, offset=-1)


class RigidBodyParams(nn.Module):
    """Mass (kg) and inertia (kg·m²) as trainable tensors that stay physical.

    Args:
        mass_kg: initial mass, kg (> 0).
        inertia_kgm2: initial 3x3 inertia, kg·m² (symmetric positive definite).
        dtype: floating dtype of the parameters.
        learn_off_diagonal: if False, the inertia's off-diagonal terms are frozen at their
            initial values (principal-axis learning only).
    """

    def __init__(
        self,
        mass_kg: float,
        inertia_kgm2: Tensor | tuple[tuple[float, float, float], ...],
        dtype: torch.dtype = torch.float64,
        learn_off_diagonal: bool = True,
    ) -> None:
        super().__init__()
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise ValueError(f"mass_kg must be positive and finite, got {mass_kg}")
        J = torch.as_tensor(inertia_kgm2, dtype=torch.float64)
        if J.shape != (3, 3) or not torch.isfinite(J).all():
            raise ValueError(f"inertia_kgm2 must be a finite 3x3 matrix, got {inertia_kgm2!r}")
        if not torch.allclose(J, J.T, atol=1e-12, rtol=1e-9):
            raise ValueError(f"inertia_kgm2 is not symmetric: {J.tolist()}")
        L, info = torch.linalg.cholesky_ex(J)
        if int(info) != 0:
            raise ValueError(f"inertia_kgm2 is not positive definite: {J.tolist()}")
        self.log_mass = nn.Parameter(torch.tensor(math.log(mass_kg), dtype=dtype))
        self.log_chol_diag = nn.Parameter(torch.log(torch.diagonal(L)).to(dtype))
        off = L[_TRIL[0], _TRIL[1]].to(dtype)
        if learn_off_diagonal:
            self.chol_off = nn.Parameter(off)
        else:
            self.register_buffer("chol_off", off)

    @classmethod
    def from_vehicle(
        cls, vehicle: VehicleParams, dtype: torch.dtype = torch.float64
    ) -> RigidBodyParams:
        """Build from a :class:`VehicleParams` (its mass and inertia)."""
        return cls(vehicle.mass_kg, vehicle.inertia_kgm2, dtype=dtype)

    def mass(self) -> Tensor:
        """Mass, kg: () tensor."""
        return torch.exp(self.log_mass)

    def cholesky(self) -> Tensor:
        """Lower-triangular Cholesky factor of the inertia: (3, 3)."""
        diag = torch.diag_embed(torch.exp(self.log_chol_diag))
        off = torch.zeros_like(diag).index_put((_TRIL[0], _TRIL[1]), self.chol_off)
        return diag + off

    def inertia(self) -> Tensor:
        """Inertia, kg·m²: (3, 3) symmetric positive definite."""
        L = self.cholesky()
        return L @ L.T

    def forward(self) -> tuple[Tensor, Tensor]:
        """Return ``(mass_kg (), inertia_kgm2 (3, 3))``."""
        return self.mass(), self.inertia()


__all__ = ["RigidBodyParams"]
