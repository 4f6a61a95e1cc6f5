r"""Attitude-estimation RMSE on a log with ground truth, and the AirIMU-style denoiser for it.

**Evaluation** (:func:`attitude_rmse`): the last ``holdout_fraction`` of the log's time span
is held out; the gyro samples of that segment are integrated (the strapdown scheme of
:func:`impc.estimation.strapdown.integrate`, each sample held over its own period) from the
ground-truth attitude at the segment's start, in one window over the whole segment as the
simulated evaluation integrates a whole flight from its initial state, and the RMS over the
segment's samples of the angle between integrated and true attitude (slerped at the sample
times) is the RMSE (rad). *Before*: the raw gyro; *after*: the denoised gyro. Beside them
(``heldout_ahrs_rmse_rad``): the Madgwick, Mahony and Fusion filters
(:mod:`impc.estimation.ahrs`, library-default gains) over the same raw samples from the same
true attitude.

**Training** (:func:`train_supervised`): the denoiser (:class:`ImuDenoiser`) is fitted on
the training part only, supervised like ``imu_plus``: for consecutive windows of
``window_samples`` samples, ``e_R = Log((R_aᵀ R_b)ᵀ ΔR)`` between the pre-integrated rotation
of the denoised samples and the true relative rotation, loss ``mean ρ(w ‖e_R‖)``
(``attitude_weight``, ``robust``). Only the attitude is supervised (the SITL's ground-truth
velocity comes from a 10 Hz topic). Deterministic given ``seed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from impc.estimation.ahrs import FilterKind, filter_rotations
from impc.estimation.preintegration import rotation_error
from impc.estimation.strapdown import integrate
from impc.imperative.denoiser import ImuDenoiser
from impc.imperative.objectives import robust
from impc.imperative.optim import NonFinite, Progress, fit
from impc.io.flight import FlightLog
from impc.reallog.config import RealAttitudeConfig
from impc.reallog.steps import (
    ImuTrack,
    imu_track,
    periods_between,
    preintegrate_periods,
    split_time_ns,
    truth_rotations,
)


@dataclass(frozen=True)
class TruthTrack:
    """A log's IMU with the true attitude at every sample and the held-out split.

    Attributes:
        track: the IMU.
        R_true: (n, 3, 3) true attitude at each sample time (body→world).
        valid: (n,) sample inside the ground truth's time span.
        split: index of the first held-out sample.
    """

    track: ImuTrack
    R_true: Tensor
    valid: Tensor
    split: int


def truth_track(flight: FlightLog, name: str, holdout_fraction: float) -> TruthTrack:
    """:class:`TruthTrack` of a log (LogError without ``/ground_truth``)."""
    track = imu_track(flight)
    R, valid = truth_rotations(flight, track.t_ns, name)
    t_split = split_time_ns(track.t_ns, holdout_fraction)
    split = int(np.searchsorted(track.t_ns, t_split, side="left"))
    return TruthTrack(track, R, valid, max(1, min(track.n - 1, split)))


def attitude_rmse(tt: TruthTrack, imu: Tensor, start: int, stop: int) -> float:
    """RMSE (rad) of integrating ``imu[start:stop]`` from the true attitude before ``start``.

    ``imu`` (n, 6); the integrated attitude after sample i is compared with the truth at
    ``t_i``, over the samples inside the ground truth's span.
    """
    # imu: (n, 6); R_true: (n, 3, 3)
    with torch.no_grad():
        g = imu[start:stop, :3]
        dt = tt.track.dt_s[start:stop]
        zeros = torch.zeros(3, dtype=g.dtype)
        R, _, _ = integrate(g, torch.zeros_like(g), dt, tt.R_true[start - 1], zeros, zeros)
    return _rmse(tt, R[1:], start, stop)


def _rmse(tt: TruthTrack, R: Tensor, start: int, stop: int) -> float:
    """RMS angle (rad) of ``R`` (stop − start, 3, 3) against the truth at ``start:stop``."""
    with torch.no_grad():
        e = rotation_error(R, tt.R_true[start:stop]).norm(dim=-1)
        ok = tt.valid[start:stop] & tt.valid[start - 1]
    if not bool(ok.any()):
        return math.nan
    return float(e[ok].pow(2).mean().sqrt())


def filter_rmse(tt: TruthTrack, kind: FilterKind, start: int, stop: int) -> float:
    """RMSE (rad) of the attitude filter ``kind`` (library-default gains) run over the raw
    ``[start, stop)`` samples from the true attitude before ``start`` (as :func:`attitude_rmse`)."""
    imu = tt.track.imu.numpy()
    R = filter_rotations(kind, tt.R_true[start - 1].numpy(), imu[start:stop, :3],
                         imu[start:stop, 3:6], tt.track.dt_s[start:stop].numpy())  # fmt: skip
    return _rmse(tt, torch.from_numpy(R), start, stop)


def train_supervised(
    tt: TruthTrack, cfg: RealAttitudeConfig, progress: Progress | None = None
) -> tuple[ImuDenoiser, list[dict[str, float]]]:
    """Fit the denoiser on the windows of the training part (module docstring).

    Raises:
        ValueError: no complete window with ground truth in the training part, or a
            non-finite loss.
    """
    W = cfg.window_samples
    edges = np.arange(1, tt.split - W + 1, W)  # first sample of each window (index ≥ 1)
    bounds = np.concatenate((tt.track.t_ns[edges], tt.track.t_ns[edges[-1:] + W]))
    periods, ok = periods_between(tt.track.t_ns, bounds) if len(edges) else (None, None)
    if periods is None or ok is None or periods.n == 0:
        raise ValueError("no supervised window in the training part")
    a = periods.first - 1  # attitude before the window
    b = periods.first + periods.count - 1  # after its last sample
    keep = tt.valid[a] & tt.valid[b]
    if not bool(keep.any()):
        raise ValueError("no supervised window with ground truth in the training part")
    dR_true = tt.R_true[a].transpose(-1, -2) @ tt.R_true[b]
    with torch.random.fork_rng():
        torch.manual_seed(cfg.seed)
        den = ImuDenoiser(cfg.denoiser)
    imu_train = tt.track.imu[: tt.split]

    def loss_fn(it: int) -> tuple[Tensor, dict[str, float]]:
        pre = preintegrate_periods(den(imu_train).imu, tt.track.dt_s, periods)
        e = rotation_error(pre.delta_R, dR_true)[keep]
        r = cfg.attitude_weight * torch.sqrt((e * e).sum(-1) + 1e-24)
        return robust(r, cfg.robust, cfg.huber_delta).mean(), {}

    groups = [{"params": list(den.parameters()), "lr": cfg.lr_network}]
    curves = fit(groups, cfg.iterations, loss_fn, progress=progress,
                 stop=NonFinite("supervised loss"))  # fmt: skip
    return den, curves


def attitude_report(tt: TruthTrack, den: ImuDenoiser | None) -> dict[str, object]:
    """Held-out (and, for reference, training-part) RMSE before and after the denoiser."""
    raw = tt.track.imu
    with torch.no_grad():
        fixed = raw if den is None else den(raw).imu
    t = tt.track.t_ns
    n = tt.track.n
    first = int(np.argmax(tt.valid.numpy())) + 1  # the training part from the first truth on
    return {
        "heldout_s": float(t[-1] - t[tt.split - 1]) * 1e-9,
        "train_s": float(t[tt.split - 1] - t[first - 1]) * 1e-9,
        "heldout_samples": n - tt.split,
        "heldout_rmse_rad": {"before": attitude_rmse(tt, raw, tt.split, n),
                             "after": attitude_rmse(tt, fixed, tt.split, n)},
        "heldout_ahrs_rmse_rad": {k.value: filter_rmse(tt, k, tt.split, n) for k in FilterKind},
        "train_rmse_rad": {"before": attitude_rmse(tt, raw, first, tt.split),
                           "after": attitude_rmse(tt, fixed, first, tt.split)},
    }  # fmt: skip


__all__ = [
    "RealAttitudeConfig",
    "TruthTrack",
    "attitude_report",
    "attitude_rmse",
    "filter_rmse",
    "train_supervised",
    "truth_track",
]
