"""Allan deviation: white noise against σ/√τ, exact ramp, analytic GM curve, read-offs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impc.sensors.allan import (
    FLICKER_FLOOR_FACTOR,
    GM_PEAK_FACTOR,
    GM_PEAK_U,
    adev_at,
    allan_deviation,
    bias_instability,
    cluster_sizes,
    gauss_markov_allan_variance,
    random_walk_coefficient,
    white_allan_variance,
)


def test_white_noise_matches_sigma_over_sqrt_tau() -> None:
    rng = np.random.default_rng(1234)
    dt, sigma_d = 0.01, 0.3  # density N = σ_d √dt = 0.03 unit·√s
    y = rng.standard_normal((200_000, 4)) * sigma_d
    taus, adev = allan_deviation(y, dt)
    expected = sigma_d * math.sqrt(dt) / np.sqrt(taus)
    ratio = adev / expected[:, None]
    m = np.round(taus / dt)
    # Relative standard error of overlapping ADEV for white noise is ≈ 0.8/√(n/m).
    tol = 4.0 * 0.8 / np.sqrt(y.shape[0] / m)
    assert np.all(np.abs(ratio - 1.0) < tol[:, None])
    np.testing.assert_allclose(random_walk_coefficient(taus, adev), 0.03, rtol=0.02)


def test_linear_rate_ramp_is_exact() -> None:
    # A rate ramp y = R t has σ(τ) = R τ / √2 exactly, with or without the mean removed.
    dt, slope = 0.005, 0.7
    y = 2.5 + slope * dt * np.arange(10_001)
    taus, adev = allan_deviation(y, dt, m=[1, 7, 100, 2500, 5000])
    np.testing.assert_allclose(taus, [0.005, 0.035, 0.5, 12.5, 25.0])
    np.testing.assert_allclose(adev, slope * taus / math.sqrt(2.0), rtol=1e-8)


def test_cluster_sizes_are_log_spaced_and_bounded() -> None:
    m = cluster_sizes(720_000, points_per_decade=10, max_tau_fraction=0.1)
    assert m[0] == 1
    assert m[-1] == 72_000
    assert np.all(np.diff(m) > 0)
    ratios = m[1:] / m[:-1]
    assert ratios[m[1:] > 100].max() < 10 ** (1 / 10) * 1.01  # ≈ 10 points per decade
    assert cluster_sizes(10, max_tau_fraction=0.5)[-1] == 5


def test_adev_at_interpolates_power_law_exactly() -> None:
    taus = np.array([0.1, 1.3, 40.0])
    adev = 2.0 / np.sqrt(taus)
    assert adev_at(taus, adev, 1.0) == pytest.approx(2.0, rel=1e-12)
    assert adev_at(taus, adev, 10.0) == pytest.approx(2.0 / math.sqrt(10.0), rel=1e-12)
    with pytest.raises(ValueError, match="tau_s"):
        adev_at(taus, adev, 100.0)


def test_bias_instability_uses_ieee_flicker_factor() -> None:
    assert pytest.approx(0.6643, abs=1e-4) == FLICKER_FLOOR_FACTOR
    taus = np.geomspace(0.1, 1000.0, 30)
    b = 3.0e-5
    curve = np.sqrt(white_allan_variance(taus, 1e-4) + (FLICKER_FLOOR_FACTOR * b) ** 2)
    curve[12] = FLICKER_FLOOR_FACTOR * b  # a curve whose minimum is exactly the floor
    assert bias_instability(taus, curve) == pytest.approx(b, rel=1e-12)


def test_gauss_markov_curve_limits_and_peak() -> None:
    sigma, T = 2.0, 10.0
    u = np.geomspace(1e-6, 1e4, 200_001)
    avar = gauss_markov_allan_variance(u * T, sigma, T)
    # Small τ: rate-random-walk-like 2σ²u/3; large τ: white-like 2σ²/u.
    assert avar[0] == pytest.approx(sigma**2 * 2 * u[0] / 3, rel=1e-5)
    assert avar[-1] == pytest.approx(sigma**2 * 2 / u[-1], rel=2e-4)
    j = int(np.argmax(avar))
    assert u[j] == pytest.approx(GM_PEAK_U, rel=1e-3)
    assert math.sqrt(avar[j]) / sigma == pytest.approx(GM_PEAK_FACTOR, rel=1e-4)
    # Both branches (Taylor below u = 1e-2, closed form above) against an independent
    # power series: 3 - 4e^-u + e^-2u = sum_k c_k u^k, c_k = (-1)^k (2^k - 4) / k!, c_1 = 2,
    # c_2 = 0, hence g(u) = -sum_{k>=3} c_k u^(k-2), free of cancellation.
    for uk in (1e-4, 9.99e-3, 1.001e-2, 0.05, 0.3):
        ref = -sum((-1) ** k * (2**k - 4) / math.factorial(k) * uk ** (k - 2) for k in range(3, 40))
        got = gauss_markov_allan_variance(np.array([uk * T]), 1.0, T)[0]
        assert got == pytest.approx(ref, rel=1e-9), uk


def test_gauss_markov_curve_matches_simulation() -> None:
    rng = np.random.default_rng(7)
    dt, T, sigma, n = 0.01, 0.5, 1.5, 400_000
    phi = math.exp(-dt / T)
    drive = rng.standard_normal(n) * sigma * math.sqrt(1 - phi**2)
    b = np.empty(n)
    b[0] = sigma * rng.standard_normal()
    for k in range(1, n):  # plain loop: the oracle shares no code with the model
        b[k] = phi * b[k - 1] + drive[k - 1]
    taus, adev = allan_deviation(b, dt, m=[5, 20, 50, 100, 200, 500])
    expected = np.sqrt(gauss_markov_allan_variance(taus, sigma, T))
    np.testing.assert_allclose(adev, expected, rtol=0.08)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"rate": np.zeros(2), "dt_s": 0.1}, "rate"),
        ({"rate": np.zeros(10), "dt_s": 0.0}, "dt_s"),
        ({"rate": np.zeros(10), "dt_s": 0.1, "m": [6]}, "m"),
        ({"rate": np.zeros(10), "dt_s": 0.1, "max_tau_fraction": 0.7}, "max_tau_fraction"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs: dict[str, object], name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}:"):
        allan_deviation(**kwargs)  # type: ignore[arg-type]
