"""IMU measurement and noise model (Epson M-G365PDC1 class) and Allan-deviation analysis."""

from impc.sensors.allan import (
    FLICKER_FLOOR_FACTOR,
    adev_at,
    allan_deviation,
    bias_instability,
    cluster_sizes,
    gauss_markov_allan_variance,
    gm_sigma_for_floor,
    random_walk_coefficient,
    white_allan_variance,
)
from impc.sensors.imu import ImuModel, ImuNoiseParams, specific_force

__all__ = [
    "FLICKER_FLOOR_FACTOR",
    "ImuModel",
    "ImuNoiseParams",
    "adev_at",
    "allan_deviation",
    "bias_instability",
    "cluster_sizes",
    "gauss_markov_allan_variance",
    "gm_sigma_for_floor",
    "random_walk_coefficient",
    "specific_force",
    "white_allan_variance",
]
