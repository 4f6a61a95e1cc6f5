"""The paper's own numbers (He, Qiu, Geng, L4DC 2025, Tables 1–3), for side-by-side columns.

Transcribed from the paper's LaTeX source; ``tests/unit/report/test_paper.py`` checks every
value against that source when ``IMPC_PAPER_TEX`` names a copy of it (it is not shipped).
``None`` marks the paper's ✗ (lost control). Table 2 holds the "Customized" (Python
simulation) rows, the setting our simulator reproduces.
"""

from __future__ import annotations

from typing import Final

VARIANTS: Final = ("imu_mpc", "imu_plus_mpc", "imu_mpc_plus", "impc")
"""Our variant keys in the paper's column order: IMU+MPC, IMU⁺+MPC, IMU+MPC⁺, iMPC."""

VARIANT_LABELS: Final = {
    "imu_mpc": "IMU+MPC",
    "imu_plus_mpc": "IMU⁺+MPC",
    "imu_plus_start_mpc": "IMU⁺(start)+MPC",
    "imu_start_mpc": "IMU(start)+MPC",
    "imu_mpc_plus": "IMU+MPC⁺",
    "impc": "iMPC",
    "ppo": "RL (PPO)",
    "madgwick_mpc": "Madgwick+MPC",
    "mahony_mpc": "Mahony+MPC",
    "fusion_mpc": "Fusion+MPC",
}

# Table 1: {variant: {initial_deg: (ST s, RMSE deg, SSE deg, IMU 1e-3 rad)}}
TABLE1_INITIAL: Final[dict[str, dict[int, tuple[float, float, float, float]]]] = {
    "imu_mpc": {10: (0.287, 0.745, 0.250, 7.730), 15: (0.330, 0.726, 0.262, 8.390),
                20: (0.336, 0.728, 0.263, 8.370)},
    "imu_plus_mpc": {10: (0.281, 0.692, 0.193, 6.470), 15: (0.299, 0.691, 0.213, 7.020),
                     20: (0.318, 0.685, 0.217, 7.270)},
    "imu_mpc_plus": {10: (0.283, 0.726, 0.216, 7.370), 15: (0.321, 0.721, 0.230, 7.980),
                     20: (0.324, 0.715, 0.224, 8.090)},
    "impc": {10: (0.275, 0.691, 0.185, 6.310), 15: (0.296, 0.688, 0.201, 6.800),
             20: (0.317, 0.684, 0.208, 7.010)},
}  # fmt: skip

Row = tuple[float, float, float, float | None] | None
# Table 2 (Customized): {kind: {speed_m_s: {variant: (ST, RMSE, SSE, IMU) or None}}}
TABLE2_WIND: Final[dict[str, dict[int, dict[str, Row]]]] = {
    "impulse": {
        10: {"imu_mpc": (0.406, 0.360, 0.169, 9.190), "imu_plus_mpc": (0.392, 0.355, 0.142, 9.010),
             "imu_mpc_plus": (0.406, 0.360, 0.168, 9.180), "ppo": (0.563, 1.721, 1.398, None),
             "impc": (0.368, 0.353, 0.132, 8.660)},
        15: {"imu_mpc": (0.454, 0.328, 0.120, 8.160), "imu_plus_mpc": (0.450, 0.316, 0.065, 7.730),
             "imu_mpc_plus": (0.454, 0.325, 0.117, 8.140), "ppo": None,
             "impc": (0.430, 0.312, 0.060, 7.570)},
        20: {"imu_mpc": (0.486, 0.361, 0.186, 6.550), "imu_plus_mpc": (0.476, 0.356, 0.139, 6.330),
             "imu_mpc_plus": (0.484, 0.361, 0.185, 6.520), "ppo": None,
             "impc": (0.470, 0.354, 0.135, 6.160)},
    },
    "step": {
        10: {"imu_mpc": (0.596, 0.396, 0.189, 6.870), "imu_plus_mpc": (0.594, 0.373, 0.183, 6.110),
             "imu_mpc_plus": (0.588, 0.392, 0.179, 6.830), "ppo": (0.747, 1.785, 1.454, None),
             "impc": (0.574, 0.352, 0.168, 5.990)},
        15: {"imu_mpc": (0.684, 0.337, 0.172, 7.190), "imu_plus_mpc": (0.670, 0.309, 0.167, 6.740),
             "imu_mpc_plus": (0.684, 0.337, 0.171, 7.180), "ppo": None,
             "impc": (0.620, 0.297, 0.149, 6.730)},
        20: {"imu_mpc": (0.704, 0.376, 0.240, 6.300), "imu_plus_mpc": (0.690, 0.317, 0.173, 6.120),
             "imu_mpc_plus": (0.704, 0.372, 0.253, 6.300), "ppo": None,
             "impc": (0.676, 0.311, 0.150, 6.110)},
    },
}  # fmt: skip

# Table 3 (iMPC, 50 % initial offset): {initial_deg: (MOI error %, mass error %)}
TABLE3_LEARNED: Final[dict[int, tuple[float, float]]] = {
    0: (0.96, 1.69), 10: (2.67, 0.85), 15: (3.41, 1.43), 20: (2.22, 0.32),
}  # fmt: skip

# Breaking wind speeds (Fig. 3): {kind: {variant: m/s}}
BREAKING_SPEED_M_S: Final = {
    "impulse": {"impc": 45.0, "ppo": 15.0},
    "step": {"impc": 35.0, "ppo": 15.0},
}

__all__ = [
    "BREAKING_SPEED_M_S",
    "TABLE1_INITIAL",
    "TABLE2_WIND",
    "TABLE3_LEARNED",
    "VARIANTS",
    "VARIANT_LABELS",
]
