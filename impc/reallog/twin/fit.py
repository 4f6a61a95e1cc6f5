r"""Effectiveness jointly with a continuous control delay δ and a first-order motor lag τ.

The logged setpoints ``u_j`` (held from ``t_j`` to ``t_{j+1}``, zero-order hold; or
interpolated linearly, for logs that record the setpoints far below the rate they were
commanded at, e.g. ``actuator_controls_0`` at 10 Hz) reach the
rotors ``δ`` later and through ``ȧ = (u(t − δ) − a) / τ``. On a grid of step ``h`` the
delayed command is averaged exactly per cell (from the piecewise-linear integral of the
hold) and lagged with the exact discretisation ``a_{i+1} = β a_i + (1 − β) ū_i``,
``β = e^{−h/τ}`` (:func:`scipy.signal.lfilter`). Per IMU interval ``[t_k, t_{k+1}]``:

.. math::
    ω_a(t_{k+1}) − ω_a(t_k) = g_{τ,a} \int_{t_k}^{t_{k+1}} a_{τ,a}\,dt + c_a Δt_k,
    \qquad f_z(t_k) = g_T\, a_T(t_k),

(over windows of ``stride`` consecutive intervals, ``f_z`` and ``a_T`` then their means
over the window) linear in the gains: at each ``(δ, τ)`` they are solved in closed form
(least squares), and ``(δ, τ)`` minimise the sum over the four channels of the residual
sum of squares, each divided by its target's total sum of squares (unit-free): a coarse
grid, then Nelder-Mead (:func:`scipy.optimize.minimize`, bounded). The gyroscopic term
``ω × Jω`` and drag are neglected (second order at a stabilised flight's rates).

Intervals: a block bootstrap over ``blocks`` contiguous time segments (seeded): each
replicate reweights the per-block normal equations and refits ``(δ, τ)`` from the point
estimate; percentile intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.signal import lfilter, lfilter_zi

from impc.arrays import F64, I64
from impc.reallog.twin.config import TwinConfig


@dataclass(frozen=True)
class FitData:
    """The samples of one fit (seconds from the first IMU sample).

    Attributes:
        t_imu_s: (n,) IMU times. gyro_rad_s: (n, 3). accel_z_m_s2: (n,) specific force z.
        t_ctrl_s: (m,) setpoint times. u: (m, 4) normalised [thrust, τx, τy, τz].
        rows: (r,) IMU intervals ``k`` (``[t_k, t_{k+1}]``) used by the fit.
    """

    t_imu_s: F64
    gyro_rad_s: F64
    accel_z_m_s2: F64
    t_ctrl_s: F64
    u: F64
    rows: I64


@dataclass(frozen=True)
class Fit:
    """``δ`` (s), ``τ`` (s), ``g_T`` (m/s²/unit), ``g_τ`` (3,) rad/s²/unit, offsets ``c``
    (3,) rad/s², the normalised loss and the per-channel R²."""

    delay_s: float
    tau_s: float
    thrust_gain_m_s2: float
    torque_gain_rad_s2: F64
    torque_offset_rad_s2: F64
    loss: float
    r2: F64


class _Problem:
    """Regressors at any ``(δ, τ)``, reduced to per-block normal equations."""

    def __init__(self, data: FitData, cfg: TwinConfig, linear: bool, ka: I64, kb: I64) -> None:
        self.d, self.h, self.linear = data, cfg.grid_dt_s, linear
        t0 = data.t_imu_s[ka[0]] - cfg.delay_max_s - 8 * cfg.tau_max_s
        t1 = data.t_imu_s[kb[-1]] + self.h
        self.grid = t0 + self.h * np.arange(math.ceil((t1 - t0) / self.h) + 1)
        tc = data.t_ctrl_s
        dt = np.diff(tc, append=tc[-1] + np.median(np.diff(tc)))
        self.knots = np.append(tc, tc[-1] + dt[-1])
        self.cum = np.concatenate((np.zeros((1, 4)), np.cumsum(data.u * dt[:, None], 0)))
        self.ta, self.tb = data.t_imu_s[ka], data.t_imu_s[kb]
        self.y_rate = data.gyro_rad_s[kb] - data.gyro_rad_s[ka]  # (r, 3)
        cs = np.concatenate(([0.0], np.cumsum(data.accel_z_m_s2)))
        f = data.accel_z_m_s2  # the window's mean specific force (trapezoid over its samples)
        self.y_f = (cs[kb] - cs[ka] + 0.5 * (f[kb] - f[ka])) / (kb - ka)
        edges = np.linspace(0, len(ka), cfg.bootstrap.blocks + 1).round().astype(np.int64)
        self.block_of = np.repeat(np.arange(cfg.bootstrap.blocks), np.diff(edges))
        self.n_blocks = cfg.bootstrap.blocks
        yy = np.concatenate((self.y_rate, self.y_f[:, None]), -1)
        self.sst = ((yy - yy.mean(0)) ** 2).sum(0)
        # block_stats by (δ, τ): the bootstrap's replicates reweight the blocks, not the
        # regressors, and their Nelder-Mead runs revisit the same points (real flight: 213
        # distinct of 1,109 evaluations)
        self._stats: dict[tuple[float, float], tuple[F64, F64, F64]] = {}

    def regressors(self, delay_s: float, tau_s: float) -> tuple[F64, F64]:
        """(r, 3) ∫ a_τ over each window, (r,) the mean of a_T over it."""
        g = self.grid
        if self.linear:  # the setpoints interpolated: cell means by the midpoint rule
            mid = g[:-1] + 0.5 * self.h - delay_s
            tc, u = self.d.t_ctrl_s, self.d.u
            ubar = np.stack([np.interp(mid, tc, u[:, c]) for c in range(4)], -1)
        else:
            U = np.stack([np.interp(g - delay_s, self.knots, self.cum[:, c]) for c in range(4)], -1)
            ubar = np.diff(U, axis=0) / self.h  # (N-1, 4) cell means
        if tau_s > 0:
            beta = math.exp(-self.h / tau_s)
            b, a = [1.0 - beta], [1.0, -beta]
            zi = lfilter_zi(b, a)[:, None] * ubar[0]
            body, _ = lfilter(b, a, ubar, axis=0, zi=zi)
            lagged = np.concatenate((ubar[:1], body), 0)  # values at the grid points
        else:
            lagged = np.concatenate((ubar[:1], ubar), 0)
        cum = np.concatenate((np.zeros((1, 4)), np.cumsum(0.5 * (lagged[1:] + lagged[:-1]), 0)))
        cum *= self.h
        ia = np.stack([np.interp(self.tb, g, cum[:, c]) - np.interp(self.ta, g, cum[:, c])
                       for c in range(1, 4)], -1)  # fmt: skip
        aT = (np.interp(self.tb, g, cum[:, 0]) - np.interp(self.ta, g, cum[:, 0])) / (
            self.tb - self.ta
        )
        return ia, aT

    def block_stats(self, delay_s: float, tau_s: float) -> tuple[F64, F64, F64]:
        """Per block and channel: XᵀX (K, 4, 2, 2), Xᵀy (K, 4, 2), yᵀy (K, 4); thrust's
        second regressor is zero (no offset). Computed once per ``(δ, τ)``; read-only."""
        key = (delay_s, tau_s)
        if key not in self._stats:
            self._stats[key] = self._block_stats(delay_s, tau_s)
        return self._stats[key]

    def _block_stats(self, delay_s: float, tau_s: float) -> tuple[F64, F64, F64]:
        ia, aT = self.regressors(delay_s, tau_s)
        r = len(aT)
        X = np.zeros((r, 4, 2))
        X[:, :3, 0], X[:, :3, 1], X[:, 3, 0] = ia, (self.tb - self.ta)[:, None], aT
        y = np.concatenate((self.y_rate, self.y_f[:, None]), -1)
        k, n = self.block_of, self.n_blocks
        return (block_sums(X[:, :, :, None] * X[:, :, None, :], k, n),
                block_sums(X * y[:, :, None], k, n), block_sums(y * y, k, n))  # fmt: skip

    def solve(self, delay_s: float, tau_s: float, w: F64) -> tuple[float, F64, F64]:
        """Loss, coefficients (4, 2) and R² (4,) with block weights ``w`` (K,)."""
        xtx, xty, yty = self.block_stats(delay_s, tau_s)
        A = np.einsum("k,kcij->cij", w, xtx)
        A[3, 1, 1] = 1.0  # thrust: no offset
        b = np.einsum("k,kci->ci", w, xty)
        coef = np.linalg.solve(A, b[..., None])[..., 0]
        sse = np.einsum("k,kc->c", w, yty) - np.einsum("ci,ci->c", coef, b)
        sst = np.where(self.sst > 0, self.sst, 1.0) * w.sum() / self.n_blocks
        return float((sse / sst).sum()), coef, 1.0 - sse / sst


def block_sums(a: F64, block_of: I64, n_blocks: int) -> F64:
    """(n_blocks, ...) sums of ``a`` (r, ...) over the rows of each block ``block_of`` (r,):
    ``np.add.at`` into zeros, by one ``np.bincount`` per element (the same additions in the
    same order, so the same bits; ~2x faster)."""
    flat = a.reshape(len(a), -1)
    out = np.stack([np.bincount(block_of, flat[:, j], n_blocks) for j in range(flat.shape[1])], -1)
    return out.reshape((n_blocks, *a.shape[1:]))


def windows(rows: I64, stride: int, step: int = 0) -> tuple[I64, I64]:
    """Windows of ``stride`` consecutive used IMU intervals: first and last sample index;
    one every ``step`` intervals (0: ``stride``, windows that do not overlap)."""
    breaks = np.flatnonzero(np.diff(rows) != 1) + 1
    ka, kb = [], []
    for run in np.split(rows, breaks):
        starts = run[: len(run) - stride + 1 : step or stride]
        ka.append(starts)
        kb.append(starts + stride)
    return np.concatenate(ka).astype(np.int64), np.concatenate(kb).astype(np.int64)


def _fit_at(p: _Problem, x: F64, w: F64) -> Fit:
    loss, coef, r2 = p.solve(float(x[0]), float(x[1]), w)
    return Fit(float(x[0]), float(x[1]), float(coef[3, 0]), coef[:3, 0].copy(),
               coef[:3, 1].copy(), loss, r2)  # fmt: skip


def _refine(p: _Problem, x0: F64, w: F64, cfg: TwinConfig) -> F64:
    """Nelder-Mead on (δ, τ) in ms from ``x0`` (s), inside the searched box."""
    res = minimize(
        lambda z: p.solve(z[0] * 1e-3, z[1] * 1e-3, w)[0], x0 * 1e3, method="Nelder-Mead",
        bounds=[(0.0, cfg.delay_max_s * 1e3), (0.0, cfg.tau_max_s * 1e3)],
        options={"xatol": 0.02, "fatol": 1e-9, "maxiter": 200},
    )  # fmt: skip
    out: F64 = np.asarray(res.x, dtype=np.float64) * 1e-3
    return out


def fit_twin(
    data: FitData, cfg: TwinConfig, linear: bool = False, stride: int = 1
) -> tuple[Fit, list[Fit]]:
    """The point fit (coarse grid, then Nelder-Mead) and the bootstrap replicates;
    ``linear``: the setpoints interpolated linearly instead of held (sparse logs);
    ``stride``: IMU intervals per window (the rate change and the mean specific force are
    taken over windows of that many consecutive intervals: less gyro noise per window)."""
    p = _Problem(data, cfg, linear, *windows(data.rows, stride))
    w1 = np.ones(p.n_blocks)
    n = cfg.coarse_points
    best = min(
        ((p.solve(d, t, w1)[0], d, t) for d in np.linspace(0, cfg.delay_max_s, n)
         for t in np.linspace(0, cfg.tau_max_s, n)),
    )  # fmt: skip
    x = _refine(p, np.array(best[1:]), w1, cfg)
    point = _fit_at(p, x, w1)
    rng = np.random.default_rng(cfg.bootstrap.seed)
    reps = []
    for _ in range(cfg.bootstrap.replicates):
        w = np.bincount(rng.integers(0, p.n_blocks, p.n_blocks), minlength=p.n_blocks)
        wf = w.astype(np.float64)
        reps.append(_fit_at(p, _refine(p, x, wf, cfg), wf))
    return point, reps


def predict_rate_change(
    data: FitData, cfg: TwinConfig, fit: Fit, linear: bool, ka: I64, kb: I64
) -> F64:
    """(r, 3) body-rate change from IMU sample ``ka`` to ``kb`` that ``fit`` predicts under
    the logged setpoints (open loop: no measured rate inside the window), rad/s."""
    p = _Problem(data, cfg, linear, ka, kb)
    ia, _ = p.regressors(fit.delay_s, fit.tau_s)
    out: F64 = ia * fit.torque_gain_rad_s2 + (p.tb - p.ta)[:, None] * fit.torque_offset_rad_s2
    return out


def interval(values: F64, level: float) -> list[float] | None:
    """Percentile interval of bootstrap values (None without replicates)."""
    if len(values) == 0:
        return None
    q = 50.0 * (1.0 - level)
    lo, hi = np.percentile(values, [q, 100.0 - q])
    return [float(lo), float(hi)]


__all__ = ["Fit", "FitData", "block_sums", "fit_twin", "interval", "predict_rate_change", "windows"]
