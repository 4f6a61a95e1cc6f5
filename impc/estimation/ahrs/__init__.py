r"""The attitude filters PX4 and ROS users fly, as onboard estimators: Madgwick, Mahony, Fusion.

Each estimator has the simulator's interface (:class:`impc.sim.plant.Estimator`) and the
classic strapdown integrator's frames and layout (:mod:`impc.estimation.strapdown`): body FLU,
world ENU (z up), attitude body→world, ``state12 = [r_W, (φ, θ, ψ), v_W, ω_B]``, started
from the true initial state. Only the attitude differs from the classic one:

* **attitude**: the filter's, updated by each sample ``(ω_k, f_k)`` over its period;
* **rate** ``ω_B``: the last gyro sample as given (as the classic one);
* **velocity and position**: the accelerometer rotated by the filter's attitude at the
  start of the period, ``a_k = R_k f_k + g_W``, ``p += v dt + ½ a dt²``, ``v += a dt``
  (the classic scheme with the filter's ``R_k`` in place of the gyro-integrated one).

The filters, their conventions (checked against ours by tests: a constant-rate rotation with
a gravity-only accelerometer gives the exact rotation):

* **Madgwick** and **Mahony**: PyPI ``ahrs`` 0.4.0, ``Madgwick.updateIMU`` and
  ``Mahony.updateIMU``. Quaternions ``(w, x, y, z)`` body→world, ``q̇ = ½ q ⊗ (0, ω)``,
  gravity's reaction along world +z (ENU-compatible). The library steps one sample of one
  flight per Python call (120–190 µs a sample here, i.e. about a minute per filter for the
  290 flights × 1,000 samples of the eval grid); :class:`MadgwickBatch` and
  :class:`MahonyBatch` compute the same update vectorised over the flights of a batch, and
  a unit test holds them equal to the library's to rounding. :class:`LibraryFilter` runs
  the library itself (the reference, and the engine ``library``).
* **Fusion**: x-io's C implementation, PyPI ``imufusion`` (``Ahrs.update_no_magnetometer``,
  gyro in °/s, accelerometer in g, float32 inside), ``CONVENTION_ENU``, quaternion
  ``(w, x, y, z)`` body→world. Its start-up (gain ramped from 10 over 3 s, heading zeroed)
  is skipped: it starts, like the others, from the true attitude.

Gains (:class:`AhrsConfig`, section ``eval.ahrs`` of ``params.yaml``): each library's
documented defaults, with the source in the field's description. Everything is deterministic
(no clock, no randomness). The estimators and filters load on first use, so the config
imports without them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from impc.estimation.ahrs.config import (
    AhrsConfig,
    Engine,
    FilterKind,
    FusionConfig,
    MadgwickConfig,
    MahonyConfig,
)

if TYPE_CHECKING:
    from impc.estimation.ahrs.estimator import (
        FilteredStrapdown,
        filter_estimator,
        filter_rotations,
        matrix_of,
        quat_of,
    )
    from impc.estimation.ahrs.filters import (
        AttitudeFilter,
        FusionFilter,
        LibraryFilter,
        MadgwickBatch,
        MahonyBatch,
        fusion_settings,
        make_filter,
    )

_LAZY = {  # name -> module: loaded on first use (the filters pull in ahrs, imufusion, numba)
    **dict.fromkeys(("FilteredStrapdown", "filter_estimator", "filter_rotations", "matrix_of",
                     "quat_of"), "impc.estimation.ahrs.estimator"),
    **dict.fromkeys(("AttitudeFilter", "FusionFilter", "LibraryFilter", "MadgwickBatch",
                     "MahonyBatch", "fusion_settings", "make_filter"),
                    "impc.estimation.ahrs.filters"),
}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'impc.estimation.ahrs' has no attribute {name!r}")


__all__ = [
    "AhrsConfig",
    "AttitudeFilter",
    "Engine",
    "FilterKind",
    "FilteredStrapdown",
    "FusionConfig",
    "FusionFilter",
    "LibraryFilter",
    "MadgwickBatch",
    "MadgwickConfig",
    "MahonyBatch",
    "MahonyConfig",
    "filter_estimator",
    "filter_rotations",
    "fusion_settings",
    "make_filter",
    "matrix_of",
    "quat_of",
]
