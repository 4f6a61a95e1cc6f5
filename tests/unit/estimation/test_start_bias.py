"""The start-of-flight gyro bias: the intercept at t = 0 of the first period's line."""

from __future__ import annotations

import numpy as np
import pytest

from impc.estimation.start_bias import intercept_weights, start_bias


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_a_ramp_through_the_bias_gives_the_bias_exactly(n: int) -> None:
    rng = np.random.default_rng(n)
    b, alpha = rng.normal(size=(5, 3)) * 1e-3, rng.normal(size=(5, 3)) * 20.0  # rad/s, rad/s²
    t = np.arange(1, n + 1)[:, None] * 0.005  # samples at the end of their 5 ms periods
    gyro = b[:, None] + alpha[:, None] * t  # (5, n, 3)
    assert np.abs(start_bias(gyro) - b).max() < 1e-12


def test_weights_are_numpy_polyfit_intercept() -> None:
    rng = np.random.default_rng(0)
    for n in (2, 4, 7):
        y = rng.normal(size=n)
        ref = np.polynomial.polynomial.polyfit(np.arange(1, n + 1.0), y, 1)[0]
        assert float(intercept_weights(n) @ y) == pytest.approx(ref, abs=1e-12)
    assert intercept_weights(4).tolist() == [1.0, 0.5, 0.0, -0.5]
    with pytest.raises(ValueError, match="at least 2"):
        intercept_weights(1)


def test_white_noise_error_is_the_weights_norm() -> None:
    """Over 40,000 draws of 4 samples of unit white noise, the estimate's std is √(Σw²) =
    √1.5 = 1.2247 (the module docstring's 1.22 σ), within 2 %."""
    noise = np.random.default_rng(3).normal(size=(40_000, 4, 3))
    std = start_bias(noise).std()
    assert std == pytest.approx(np.sqrt(1.5), rel=0.02)
