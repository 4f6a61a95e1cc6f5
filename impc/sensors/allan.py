r"""Overlapping Allan deviation of a rate signal, and the analytic curves of the noise terms.

Conventions (IEEE Std 952-1997, Annex C; IEEE Std 1293-2018):

* A rate signal ``y`` (rad/s or m/s²) sampled every ``dt`` is integrated to
  :math:`\theta_k = \sum_{j<k} y_j\,dt`. For a cluster of ``m`` samples, :math:`\tau = m\,dt`,
  the overlapping Allan variance is

  .. math:: \sigma^2(\tau) = \frac{1}{2\tau^2 (n - 2m + 1)}
            \sum_{k=0}^{n-2m} (\theta_{k+2m} - 2\theta_{k+m} + \theta_k)^2 .

* White rate noise of density ``N`` (rad/s/√Hz = rad/√s, the angle random walk; or
  m/s²/√Hz, the velocity random walk) gives :math:`\sigma(\tau) = N/\sqrt{\tau}`, so ``N``
  is read off the curve at τ = 1 s.
* Flicker (1/f) rate noise of coefficient ``B`` (the *bias instability*) gives a flat floor
  :math:`\sigma = B\sqrt{2\ln 2/\pi} \approx 0.664\,B`; ``B`` is therefore the minimum of the
  curve divided by :data:`FLICKER_FLOOR_FACTOR`. (Some vendors quote the minimum itself;
  this project uses the IEEE coefficient everywhere, see :mod:`impc.sensors.imu`.)
* A first-order Gauss–Markov process of stationary standard deviation σ and correlation
  time T (Xing & Gebre-Egziabher 2008; IEEE 952 Table C.2 with q_c = 2σ²/T), u = τ/T:

  .. math:: \sigma^2(\tau) = \frac{2\sigma^2}{u}
            \left[1 - \frac{3 - 4e^{-u} + e^{-2u}}{2u}\right],

  which rises like :math:`\sqrt{2\sigma^2\tau/(3T)}` for τ ≪ T, peaks at u ≈ 1.893 with
  σ(τ) ≈ 0.6174 σ, and falls like :math:`\sqrt{2\sigma^2 T/\tau}` for τ ≫ T.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FLICKER_FLOOR_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""Allan-deviation floor of flicker rate noise per unit bias instability, ≈ 0.6643."""

GM_PEAK_U = 1.8926
"""τ/T at which the Allan deviation of a first-order Gauss–Markov process peaks."""

GM_PEAK_FACTOR = 0.61736
"""Peak Allan deviation of a first-order Gauss–Markov process per unit stationary σ."""

_SERIES_U = 1e-2  # below this u the GM formula cancels badly; use its Taylor series


def cluster_sizes(
    n_samples: int, points_per_decade: int = 10, max_tau_fraction: float = 0.1
) -> NDArray[np.int64]:
    """Log-spaced cluster sizes ``m`` from 1 to ``max_tau_fraction * n_samples``.

    Args:
        n_samples: Length of the recording, samples (>= 3).
        points_per_decade: Cluster sizes per decade of τ before rounding and de-duplication.
        max_tau_fraction: Largest τ as a fraction of the record length, in (0, 0.5]. The
            default 0.1 keeps at least ten independent clusters at the longest τ.

    Returns:
        Strictly increasing integer cluster sizes, shape (K,).
    """
    if n_samples < 3:
        raise ValueError(f"n_samples: need at least 3 samples, got {n_samples}")
    if points_per_decade < 1:
        raise ValueError(f"points_per_decade: must be >= 1, got {points_per_decade}")
    if not 0.0 < max_tau_fraction <= 0.5:
        raise ValueError(f"max_tau_fraction: must be in (0, 0.5], got {max_tau_fraction}")
    m_max = max(1, min(int(n_samples * max_tau_fraction), n_samples // 2))
    count = max(2, math.ceil(math.log10(m_max) * points_per_decade) + 1)
    return np.unique(np.round(np.geomspace(1.0, m_max, count)).astype(np.int64))


def allan_deviation(
    rate: ArrayLike,
    dt_s: float,
    m: ArrayLike | None = None,
    *,
    points_per_decade: int = 10,
    max_tau_fraction: float = 0.1,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Overlapping Allan deviation of a rate signal along its first axis.

    Vectorised with one cumulative sum: O(n) per cluster size, so an hour at 200 Hz
    (720k samples, six channels) takes well under a second for ~30 cluster sizes.

    Args:
        rate: Rate samples, shape (n, ...), e.g. rad/s or m/s²; trailing axes are channels.
        dt_s: Sample period, s.
        m: Cluster sizes in samples, each in [1, n // 2]; default :func:`cluster_sizes`.
        points_per_decade: Passed to :func:`cluster_sizes` when ``m`` is None.
        max_tau_fraction: Passed to :func:`cluster_sizes` when ``m`` is None.

    Returns:
        ``(taus_s, adev)``: averaging times (K,) in s and Allan deviations (K, ...) in the
        unit of ``rate``.
    """
    # rate: (n, ...) ; theta: (n + 1, ...) integrated rate
    y = np.asarray(rate, dtype=np.float64)
    if y.ndim == 0 or y.shape[0] < 3:
        raise ValueError(f"rate: need at least 3 samples along axis 0, got shape {y.shape}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s: must be positive and finite, got {dt_s}")
    n = y.shape[0]
    if m is None:
        sizes = cluster_sizes(n, points_per_decade, max_tau_fraction)
    else:
        sizes = np.asarray(m, dtype=np.int64).reshape(-1)
        if sizes.size == 0 or sizes.min() < 1 or sizes.max() > n // 2:
            raise ValueError(f"m: cluster sizes must lie in [1, {n // 2}], got {sizes}")
    # Removing the mean changes nothing in exact arithmetic (the second difference kills a
    # linear θ) but keeps θ small, so the differences lose fewer digits.
    y = y - y.mean(axis=0)
    theta = np.concatenate((np.zeros((1, *y.shape[1:])), np.cumsum(y, axis=0) * dt_s))
    adev = np.empty((sizes.size, *y.shape[1:]))
    for i, mi in enumerate(sizes.tolist()):
        d = theta[2 * mi :] - 2.0 * theta[mi : n + 1 - mi] + theta[: n + 1 - 2 * mi]
        tau = mi * dt_s
        adev[i] = np.sqrt(np.mean(d * d, axis=0) / (2.0 * tau * tau))
    return sizes.astype(np.float64) * dt_s, adev


def adev_at(taus_s: ArrayLike, adev: ArrayLike, tau_s: float) -> NDArray[np.float64]:
    """Allan deviation at ``tau_s`` by linear interpolation in log-log coordinates.

    Exact for a pure power law between the bracketing points.

    Args:
        taus_s: Averaging times (K,), s, increasing.
        adev: Allan deviations (K, ...).
        tau_s: Where to read the curve, s; must lie within ``taus_s``.

    Returns:
        Allan deviation at ``tau_s``, shape (...).
    """
    t = np.asarray(taus_s, dtype=np.float64)
    a = np.asarray(adev, dtype=np.float64)
    if not t[0] <= tau_s <= t[-1]:
        raise ValueError(f"tau_s: {tau_s} s is outside the computed range [{t[0]}, {t[-1]}] s")
    j = int(np.clip(np.searchsorted(t, tau_s), 1, t.size - 1))
    w = (math.log(tau_s) - math.log(t[j - 1])) / (math.log(t[j]) - math.log(t[j - 1]))
    out: NDArray[np.float64] = np.exp((1.0 - w) * np.log(a[j - 1]) + w * np.log(a[j]))
    return out


def random_walk_coefficient(taus_s: ArrayLike, adev: ArrayLike) -> NDArray[np.float64]:
    """White-noise density (angle / velocity random walk) read at τ = 1 s.

    Args:
        taus_s: Averaging times (K,), s.
        adev: Allan deviations (K, ...), e.g. rad/s.

    Returns:
        ``N`` in (unit of rate)·√s, e.g. rad/√s, shape (...). Valid where white noise
        dominates at 1 s, as for MEMS IMUs.
    """
    return adev_at(taus_s, adev, 1.0)


def bias_instability(taus_s: ArrayLike, adev: ArrayLike) -> NDArray[np.float64]:
    """IEEE bias-instability coefficient: minimum of the curve / :data:`FLICKER_FLOOR_FACTOR`.

    Args:
        taus_s: Averaging times (K,), s (only their count is checked).
        adev: Allan deviations (K, ...), e.g. rad/s.

    Returns:
        ``B`` in the unit of rate, shape (...).
    """
    a = np.asarray(adev, dtype=np.float64)
    if a.shape[0] != np.asarray(taus_s).shape[0]:
        raise ValueError(f"adev: {a.shape[0]} rows for {np.asarray(taus_s).shape[0]} taus")
    out: NDArray[np.float64] = a.min(axis=0) / FLICKER_FLOOR_FACTOR
    return out


def gauss_markov_allan_variance(
    taus_s: ArrayLike, sigma: float, corr_time_s: float
) -> NDArray[np.float64]:
    """Analytic Allan variance of a first-order Gauss–Markov rate process (module docstring).

    Args:
        taus_s: Averaging times, s, any shape.
        sigma: Stationary standard deviation of the process, unit of rate.
        corr_time_s: Correlation time T, s (> 0).

    Returns:
        Allan variance, (unit of rate)², shape of ``taus_s``.
    """
    u = np.asarray(taus_s, dtype=np.float64) / corr_time_s
    small = u < _SERIES_U
    us = np.where(small, 1.0, u)  # keep the exact branch away from its cancellation
    exact = (2.0 / us) * (1.0 - (3.0 - 4.0 * np.exp(-us) + np.exp(-2.0 * us)) / (2.0 * us))
    series = u * (2.0 / 3.0 - u * (0.5 - u * (7.0 / 30.0 - u / 12.0)))
    out: NDArray[np.float64] = sigma**2 * np.where(small, series, exact)
    return out


def white_allan_variance(taus_s: ArrayLike, density: float) -> NDArray[np.float64]:
    """Analytic Allan variance ``N²/τ`` of white rate noise of density ``N`` (unit·√s)."""
    out: NDArray[np.float64] = density**2 / np.asarray(taus_s, dtype=np.float64)
    return out


def gm_sigma_for_floor(density: float, floor: float, corr_time_s: float, name: str) -> float:
    r"""Stationary σ of a Gauss–Markov bias whose sum with white noise has Allan floor ``floor``.

    The total curve is :math:`\sigma^2(\tau) = N^2/\tau + \sigma_b^2 g(\tau/T)`, g the unit-σ
    GM Allan variance. It touches the floor ``f`` from above, before the GM peak, exactly when
    :math:`\sigma_b^2 = \max_{\tau_w < \tau \le 1.893T} (f^2 - N^2/\tau) / g(\tau/T)`,
    :math:`\tau_w = (N/f)^2`; the maximiser is where the curve has its minimum f. A
    maximiser at the GM peak means the curve still falls there: T is too short. With N = 0
    the GM peak itself is put at the floor.

    Args:
        density: White-noise density N, unit·√s (rad/√s or m/s/√s).
        floor: Target Allan-deviation minimum, unit (rad/s or m/s²).
        corr_time_s: Gauss–Markov correlation time T, s.
        name: Parameter named in the error when T is too short.

    Returns:
        σ_b in the unit of ``floor``.
    """
    if floor == 0.0:
        return 0.0
    if density == 0.0:
        return floor / GM_PEAK_FACTOR
    tau_white = (density / floor) ** 2  # white noise alone has fallen to the floor here
    tau_peak = GM_PEAK_U * corr_time_s
    if tau_peak <= tau_white:
        raise ValueError(
            f"{name}: {corr_time_s} s is too short; the Gauss-Markov peak ({tau_peak:.3g} s) "
            f"precedes the time white noise reaches the bias floor ({tau_white:.3g} s)"
        )
    taus = np.geomspace(tau_white, tau_peak, 8193)[1:]
    need = (floor**2 - density**2 / taus) / gauss_markov_allan_variance(taus, 1.0, corr_time_s)
    j = int(np.argmax(need))
    if j == taus.size - 1:
        raise ValueError(
            f"{name}: {corr_time_s} s is too short for a Gauss-Markov bias to give an Allan "
            "minimum at the bias instability (the curve still falls at the GM peak); increase it"
        )
    return math.sqrt(float(need[j]))


__all__ = [
    "FLICKER_FLOOR_FACTOR",
    "GM_PEAK_FACTOR",
    "GM_PEAK_U",
    "adev_at",
    "allan_deviation",
    "bias_instability",
    "cluster_sizes",
    "gauss_markov_allan_variance",
    "gm_sigma_for_floor",
    "random_walk_coefficient",
    "white_allan_variance",
]
