r"""The gyro bias of a flight that starts at rest in rate, fitted over its first control period.

The per-flight half of the gyro's turn-on bias is what limits every IMU-only estimate of a
closed-loop flight here (docs/TRAINING.md "The start-of-flight gyro bias"): once the MPC
acts on the biased estimate, it drives the *estimated* rate to zero, so the true rate runs at
``−b`` while the gyro reads the same stream a flight without bias would give. Gravity does
not reveal it either: on a multirotor the accelerometer reads the thrust along body z (plus
drag), not the direction of gravity. The one moment the bias shows is the start: every flight
starts at rest in rate (:func:`impc.sim.simulator.initial_state`), and over the first control
period the torque is one held command, so the true rate is a line through zero,
``ω(t) = α t`` (``ω × Jω = 0`` at rest; the Iris has no motor lag or delay). The period's
``n`` gyro samples, at ``t_i = i·dt`` (``i = 1..n``: each at the end of its sample period),
read ``ỹ_i = b + α t_i + noise``; the least-squares line through them crosses ``t = 0`` at
the estimate

.. math:: \hat b = \sum_i w_i\,\tilde y_i,\qquad
          w_i = \frac{1}{n} - \frac{\bar x\,(x_i - \bar x)}{\sum_j (x_j - \bar x)^2},\ x_i = i,

whose weights do not depend on ``dt`` (for n = 4: 1, ½, 0, −½). Its error is the white noise
through the weights (σ·√(Σw²) = 1.22 σ per axis at n = 4) plus the process noise's rate walk
over the period; a constant angular acceleration from wind drag in the period does not bias it.
"""

from __future__ import annotations

import numpy as np

from impc.arrays import F64


def intercept_weights(n: int) -> F64:
    """Weights (n,) whose dot product with ``n`` equally spaced samples at ``t = 1..n`` steps
    is the intercept at ``t = 0`` of their least-squares line.

    Raises:
        ValueError: ``n < 2`` (a line needs two samples).
    """
    if n < 2:
        raise ValueError(f"start bias: a line needs at least 2 samples, got {n}")
    x = np.arange(1, n + 1, dtype=np.float64)
    d = x - x.mean()
    w: F64 = 1.0 / n - x.mean() * d / float(d @ d)
    return w


def start_bias(gyro_first: F64) -> F64:
    """The gyro bias (..., 3) from the first ``n`` samples (..., n, 3) of flights at rest."""
    w = intercept_weights(gyro_first.shape[-2])
    out: F64 = np.einsum("n,...nc->...c", w, gyro_first)
    return out


__all__ = ["intercept_weights", "start_bias"]
