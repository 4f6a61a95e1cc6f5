r"""From PX4's normalised setpoints to physical thrust and torque: the allocation's scales.

PX4's control allocation (``ControlAllocationPseudoInverse``) maps the normalised wrench
``v = [T_n, τx_n, τy_n, τz_n]`` to motor commands ``u = P v``: ``P`` is the pseudo-inverse
of the effectiveness matrix ``B`` of the rotor geometry, its columns rescaled: roll and
pitch together by ``sqrt(max(|P_x|², |P_y|²) / (n/2))``, yaw by its largest entry, thrust
by the mean per-rotor thrust entry. With a linear thrust model (``THR_MDL_FAC = 0``:
rotor thrust ``f_i = f_max u_i``) the delivered wrench is ``f_max B_real P v``, so
``D = B_real P`` (per unit ``f_max``) is the physical wrench per unit setpoint; for a
full-rank geometry ``B_real = diag(1, s, s, 1) B`` (``s`` the metres per unit of the
``CA_ROTOR`` positions) and ``D`` is diagonal. The older PX4 mixers (``actuator_controls_0``)
are assumed to normalise the same way (their quad-X table has the same ±0.707 / ±1 / 1).

Rows and axes are body FLU (``[T, τx, τy, τz]``); ``CA_ROTOR{i}_PX/PY`` are FRD (``y``
flips). A rotor's yaw row is its signed moment coefficient ``k_i`` (m): ``τz = k_i f_i``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from impc.arrays import F64
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.vehicle import VehicleParams


@dataclass(frozen=True)
class RotorGeometry:
    """Rotor hubs and yaw coefficients in body FLU, and where they come from.

    Attributes:
        xy_m: (n, 2) hub positions, m.
        yaw_coeff_m: (n,) signed reaction torque per newton, m.
        source: how the numbers were obtained (for the report).
    """

    xy_m: F64
    yaw_coeff_m: F64
    source: str

    def effectiveness(self) -> F64:
        """``B`` (4, n): wrench per newton of each rotor."""
        n = len(self.yaw_coeff_m)
        return np.stack((np.ones(n), self.xy_m[:, 1], -self.xy_m[:, 0], self.yaw_coeff_m))

    @property
    def arm_length_m(self) -> float:
        """Mean hub distance from the centre, m."""
        return float(np.hypot(self.xy_m[:, 0], self.xy_m[:, 1]).mean())

    @property
    def arm_angle_rad(self) -> float:
        """Mean angle of the hubs from the body x axis, folded into (0, π/2), rad."""
        return float(np.arctan2(np.abs(self.xy_m[:, 1]), np.abs(self.xy_m[:, 0])).mean())

    @property
    def yaw_moment_coeff_m(self) -> float:
        """Mean |k_i|, m."""
        return float(np.abs(self.yaw_coeff_m).mean())


def vehicle_geometry(vehicle: VehicleParams, source: str) -> RotorGeometry:
    """The X geometry of a vehicle file (:func:`impc.dynamics.mixer.mixer_matrix`)."""
    B = mixer_matrix(vehicle).numpy()
    return RotorGeometry(np.stack((-B[2], B[1]), -1), B[3].copy(), source)


def log_geometry(params: dict[str, Any], arm_length_m: float) -> RotorGeometry | None:
    """Geometry from ``CA_ROTOR_COUNT`` / ``CA_ROTOR{i}_PX/PY/KM``, positions rescaled so
    that the mean hub distance is ``arm_length_m`` (the parameters' units are arbitrary);
    None where the log has no such parameters (older PX4) or they are degenerate."""
    n = int(params.get("CA_ROTOR_COUNT", 0) or 0)
    keys = [f"CA_ROTOR{i}_{k}" for i in range(n) for k in ("PX", "PY", "KM")]
    if n < 4 or any(k not in params for k in keys):
        return None
    x = np.array([float(params[f"CA_ROTOR{i}_PX"]) for i in range(n)])
    y = -np.array([float(params[f"CA_ROTOR{i}_PY"]) for i in range(n)])  # FRD -> FLU
    # PX4 KM > 0: CCW seen from above, whose reaction torque is negative about +z_B
    k = -np.array([float(params[f"CA_ROTOR{i}_KM"]) for i in range(n)])
    r = float(np.hypot(x, y).mean())
    if not r > 0 or np.linalg.matrix_rank(np.stack((np.ones(n), y, -x, k))) < 4:
        return None
    s = arm_length_m / r
    src = (f"log parameters CA_ROTOR0..{n - 1}_PX/PY/KM (shape and yaw coefficients), "
           f"scaled to a mean arm of {arm_length_m:.4g} m")  # fmt: skip
    return RotorGeometry(np.stack((x * s, y * s), -1), k, src)


def normalised_allocation(geometry: RotorGeometry) -> F64:
    """PX4's normalised allocation ``P`` (n, 4): motor command per unit setpoint."""
    P: F64 = np.linalg.pinv(geometry.effectiveness()).astype(np.float64)
    n = P.shape[0]
    rp = math.sqrt(max(float(P[:, 1] @ P[:, 1]), float(P[:, 2] @ P[:, 2])) / (n / 2.0))
    thrust_rows = np.abs(P[:, 0])
    scale = np.array([
        float(thrust_rows[thrust_rows > 1e-9].mean()), rp, rp, float(np.abs(P[:, 3]).max()),
    ])  # fmt: skip
    out: F64 = P / scale
    return out


def wrench_per_unit(geometry: RotorGeometry) -> F64:
    """``D = B P`` (4, 4): physical ``[T (N), τ (N·m)]`` per unit setpoint, per N of ``f_max``."""
    out: F64 = geometry.effectiveness() @ normalised_allocation(geometry)
    return out


__all__ = [
    "RotorGeometry",
    "log_geometry",
    "normalised_allocation",
    "vehicle_geometry",
    "wrench_per_unit",
]
