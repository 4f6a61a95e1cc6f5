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

:class:`StartBiasStrapdown` is the classic integration of the gyro less that bias (the eval's
IMU(start)+MPC, no learning): it fits the bias on the first block it is given (the simulator
hands over one control period per block) and takes it off every sample of the flight.
"""

from __future__ import annotations

import numpy as np

from impc.arrays import F64
from impc.estimation.strapdown_fast import FastStrapdown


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


class StartBiasStrapdown:
    """The classic strapdown of the gyro less its start bias (numpy in, numpy out).

    Args:
        R0_wb, v0_w, p0_w: (B, 3, 3), (B, 3), (B, 3) true initial state (at rest in rate).
    """

    def __init__(self, R0_wb: F64, v0_w: F64, p0_w: F64) -> None:
        self.inner = FastStrapdown(R0_wb, v0_w, p0_w)
        self.bias_rad_s: F64 | None = None  # (B, 3), from the first block

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Integrate (B, n, 3) gyro (rad/s) and accelerometer (m/s²) samples."""
        if self.bias_rad_s is None:
            self.bias_rad_s = start_bias(gyro)
        self.inner.update_block(np.ascontiguousarray(gyro - self.bias_rad_s[:, None]), accel, dt_s)

    def state12(self) -> F64:
        """Current estimate (B, 12)."""
        return self.inner.state12()


__all__ = ["StartBiasStrapdown", "intercept_weights", "start_bias"]
