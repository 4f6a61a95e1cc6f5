"""The controllers the paper compares, built from the trained models on disk.

| variant | estimator | MPC dynamics parameters |
|---|---|---|
| ``imu_mpc`` (IMU+MPC) | classic strapdown integrator | initial guess |
| ``imu_plus_mpc`` (IMU⁺+MPC) | denoiser trained alone (``models/imu_plus``) | initial guess |
| ``imu_plus_start_mpc`` | the same, on start-debiased gyro (``models/imu_plus_start``) | guess |
| ``imu_start_mpc`` (IMU(start)+MPC) | classic strapdown of the start-debiased gyro | guess |
| ``imu_mpc_plus`` (IMU+MPC⁺) | classic strapdown integrator | learned (``models/mpc_plus``) |
| ``impc`` (iMPC) | denoiser learned jointly (``models/impc``) | learned jointly (``models/impc``) |
| ``ppo`` (RL) | classic strapdown integrator | — (policy in ``models/ppo``) |
| ``madgwick_mpc`` (Madgwick+MPC) | Madgwick filter (PyPI ``ahrs``) | initial guess |
| ``mahony_mpc`` (Mahony+MPC) | Mahony filter (PyPI ``ahrs``) | initial guess |
| ``fusion_mpc`` (Fusion+MPC) | x-io Fusion AHRS (PyPI ``imufusion``) | initial guess |

The three AHRS rows are IMU+MPC with another attitude source (``impc.estimation.ahrs``: the
filter's attitude, the gyro's rate, velocity from the accelerometer rotated by the filter's
attitude), at the gains of ``eval.ahrs`` (:class:`~impc.estimation.ahrs.AhrsConfig`: each
library's defaults unless set).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from impc.arrays import F64
from impc.config import problem
from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.estimation.ahrs.config import AhrsConfig
from impc.evaluation.names import AHRS_FILTER_OF, MODEL_OF, Variant
from impc.sim.simulator import Controller, EstimatorFactory

FallbackRate = Callable[[F64, F64, float], F64]
"""(B, n, 3) gyro and accelerometer of B flights, the sample period (s) → (B,) mean
fall-back weight."""

LEARNED_PARAMS_FILE = "learned_params.json"


@dataclass(frozen=True)
class Flyable:
    """A variant ready to fly: a controller factory and an estimator factory, and for a
    learned IMU with an input envelope the per-flight rate at which it falls back."""

    variant: Variant
    make_controller: Callable[[], Controller]
    estimator: EstimatorFactory | None
    believed: VehicleParams | None
    fallback_rate: FallbackRate | None = None


def model_dir(models_dir: Path, variant: Variant) -> Path | None:
    """The model folder a variant needs, checked to exist (None for IMU+MPC)."""
    name = MODEL_OF[variant]
    if name is None:
        return None
    folder = Path(models_dir) / name
    if not folder.is_dir():
        raise ImpcError(
            f"no trained model for variant {variant.value} "
            f"(run: impc-pipeline train --variant {name})",
            folder,
        )
    return folder


def learned_vehicle(folder: Path, base: VehicleParams) -> VehicleParams:
    """``base`` with the mass and inertia of ``folder/learned_params.json``."""
    path = folder / LEARNED_PARAMS_FILE
    if not path.is_file():
        raise ImpcError("missing learned_params.json", folder)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        mass = float(data["mass_kg"])
        J = tuple(tuple(float(v) for v in row) for row in data["inertia_kgm2"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ImpcError(f"unreadable learned parameters ({exc})", path) from None
    try:
        return base.with_rigid_body(mass, J)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ImpcError(f"unphysical learned parameters ({problem(exc)})", path) from None


def learned_estimator(folder: Path) -> EstimatorFactory:
    """The denoiser-based onboard estimator saved in ``folder``."""
    from impc.imperative.onboard import load_denoised_estimator

    return load_denoised_estimator(folder)


def ahrs_estimator(variant: Variant, gains: AhrsConfig | None = None) -> EstimatorFactory:
    """The attitude-filter estimator of an AHRS variant (``gains``; default: the libraries')."""
    from impc.estimation.ahrs import FilterKind, filter_estimator

    return filter_estimator(FilterKind(AHRS_FILTER_OF[variant]), gains)


def learned_fallback_rate(folder: Path) -> FallbackRate | None:
    """The fall-back rate of the denoiser saved in ``folder`` (None: it has no envelope)."""
    from impc.imperative.onboard import load_fallback_rate

    return load_fallback_rate(folder)


def load(
    variant: Variant, models_dir: Path, guess: VehicleParams, mpc: MPCConfig,
    ahrs: AhrsConfig | None = None,
) -> Flyable:  # fmt: skip
    """Build ``variant`` from ``models_dir``; ``guess`` is the initial-guess vehicle,
    ``ahrs`` the filters' gains (default: each library's)."""
    folder = model_dir(models_dir, variant)
    if variant is Variant.PPO:
        from impc.baselines.ppo import PPOController

        assert folder is not None
        return Flyable(variant, lambda: PPOController(folder), None, None)
    believed = guess
    estimator: EstimatorFactory | None = None
    rate: FallbackRate | None = None
    if variant in (Variant.IMU_MPC_PLUS, Variant.IMPC):
        assert folder is not None
        believed = learned_vehicle(folder, guess)
    if variant in (Variant.IMU_PLUS_MPC, Variant.IMU_PLUS_START_MPC, Variant.IMPC):
        assert folder is not None
        estimator = learned_estimator(folder)
        rate = learned_fallback_rate(folder)
    if variant in AHRS_FILTER_OF:
        estimator = ahrs_estimator(variant, ahrs)
    if variant is Variant.IMU_START_MPC:
        from impc.estimation.start_bias import StartBiasStrapdown

        estimator = StartBiasStrapdown
    return Flyable(variant, lambda: MPCController(believed, mpc), estimator, believed, rate)


__all__ = [
    "MODEL_OF",
    "FallbackRate",
    "Flyable",
    "Variant",
    "ahrs_estimator",
    "learned_vehicle",
    "load",
    "model_dir",
]
