r"""Open-loop replay of the logged setpoints, and the twin's fit chosen by it.

Replay: from the measured body rate at a window's first IMU sample ``k_a``, the setpoints
are fed through a fitted model (gains, offsets, delay, lag: :func:`.fit.predict_rate_change`)
with no measured rate inside the window; the predicted rate at every sample up to ``k_b``
is ``ω(k_a) + Δω̂(k_a → k)``.

Why a selection: :func:`.fit.fit_twin` at one IMU interval per window fits the rate change
of one 4.5 ms step, where gyro noise dominates and the delay and lag are barely seen; the
twin is flown for a horizon of many steps. For a fixed ``(δ, τ)`` the rate change over a
window of ``S`` intervals is linear in the gains and offsets, so a fit at ``S`` intervals
per window *is* the least-squares fit of the open-loop replay at that horizon. Which
window length, and (for logs whose setpoints are sparse) whether the setpoints are held or
interpolated, is chosen on held-in data: each candidate is fitted on the first
``1 − validation_fraction`` of the used samples and scored by its replay RMSE at
``select_horizon_s`` over overlapping windows of the rest; the best is refitted on all the
samples given (with the bootstrap). Nothing outside ``data.rows`` is looked at: a caller
holding out a test part passes only the training rows.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import numpy as np

from impc.arrays import F64, I64
from impc.errors import LogError
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.fit import Fit, FitData, fit_twin, predict_rate_change, windows


def replay_rates(
    data: FitData, cfg: TwinConfig, fit: Fit, linear: bool, ka: I64, stride: int
) -> F64:
    """(w, stride + 1, 3) replayed body rate at samples ``ka + j``, j = 0..stride, rad/s:
    the gyro at ``ka`` plus the change ``fit`` predicts under the logged setpoints."""
    j = np.arange(1, stride + 1)
    kb = (ka[:, None] + j[None, :]).ravel()
    d = predict_rate_change(data, cfg, fit, linear, np.repeat(ka, stride), kb)
    start = data.gyro_rad_s[ka]
    out: F64 = np.concatenate((start[:, None], start[:, None] + d.reshape(len(ka), stride, 3)), 1)
    return out


def rate_rmse(data: FitData, cfg: TwinConfig, fit: Fit, linear: bool, ka: I64, kb: I64) -> float:
    """RMSE of the body-rate vector at ``kb`` replayed from ``ka``, rad/s."""
    pred = data.gyro_rad_s[ka] + predict_rate_change(data, cfg, fit, linear, ka, kb)
    return float(np.sqrt(((data.gyro_rad_s[kb] - pred) ** 2).sum(-1).mean()))


def _candidates(cfg: TwinConfig, sparse: bool, rate_hz: float) -> list[tuple[bool, int]]:
    holds = {"hold": [False], "linear": [True]}.get(cfg.setpoint_hold, [False, True] if sparse
                                                    else [False])  # fmt: skip
    strides = sorted({max(1, round(w * rate_hz)) for w in cfg.select_windows_s})
    return [(lin, s) for lin in holds for s in strides]


def fit_for_replay(
    data: FitData, cfg: TwinConfig, sparse: bool, rate_hz: float
) -> tuple[Fit, list[Fit], dict[str, Any]]:
    """The twin's point fit and bootstrap replicates, and what was chosen and why.

    ``sparse``: setpoints logged below half the IMU rate (``setpoint_hold: auto`` then tries
    both the held and the interpolated setpoints). ``select_horizon_s = 0``: no selection
    (``window_s``, ``setpoint_hold`` as given). The bootstrap replicates refit ``(δ, τ)``,
    gains and offsets at the chosen candidate (the choice itself is not redone).
    """
    if cfg.select_horizon_s <= 0:
        linear = cfg.setpoint_hold == "linear" or (cfg.setpoint_hold == "auto" and sparse)
        stride = max(1, round(cfg.window_s * rate_hz))
        point, reps = fit_twin(data, cfg, linear, stride)
        return point, reps, {"selection": "none (select_horizon_s = 0)", "linear": linear,
                             "window_imu_intervals": stride}  # fmt: skip
    horizon = max(1, round(cfg.select_horizon_s * rate_hz))
    edges = np.linspace(0, len(data.rows), cfg.validation_folds + 1).round().astype(np.int64)
    if cfg.validation_folds == 1:  # the last validation_fraction of the rows only
        edges[0] = round((1.0 - cfg.validation_fraction) * len(data.rows))
    folds = []
    for lo, hi in itertools.pairwise(edges):
        va, vb = windows(data.rows[lo:hi], horizon, max(1, horizon // 5))
        folds.append((replace(data, rows=np.delete(data.rows, np.s_[lo:hi])), va, vb))
    n_windows = sum(len(va) for _, va, _ in folds)
    if n_windows == 0:
        raise LogError(
            f"the validation part is shorter than select_horizon_s = "
            f"{cfg.select_horizon_s:g} s: no candidate can be judged"
        )
    quiet = cfg.model_copy(update={"bootstrap": cfg.bootstrap.model_copy(update={"replicates": 0})})
    scores = []
    for linear, stride in _candidates(cfg, sparse, rate_hz):
        sse = 0.0
        for rest, va, vb in folds:
            if len(va):
                f, _ = fit_twin(rest, quiet, linear, stride)
                sse += len(va) * rate_rmse(data, cfg, f, linear, va, vb) ** 2
        scores.append({"linear": linear, "window_imu_intervals": stride,
                       "validation_rate_rmse_rad_s": float(np.sqrt(sse / n_windows))})  # fmt: skip
    best = min(scores, key=lambda s: float(s["validation_rate_rmse_rad_s"]))
    linear, stride = bool(best["linear"]), int(best["window_imu_intervals"])
    point, reps = fit_twin(data, cfg, linear, stride)
    info = {
        "selection": f"open-loop rate replay RMSE at {cfg.select_horizon_s:g} s over "
        f"{n_windows} overlapping windows of {cfg.validation_folds} contiguous validation "
        "fold(s), each candidate fitted on the rest; the best refitted on all",
        "linear": linear,
        "window_imu_intervals": stride,
        "candidates": scores,
    }
    return point, reps, info


__all__ = ["fit_for_replay", "rate_rmse", "replay_rates"]
