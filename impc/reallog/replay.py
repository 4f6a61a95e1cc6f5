r"""Replay objective on a real log: the denoiser and the effectiveness gains, jointly.

The upper level of DESIGN §5 with the logged (normalised) control, the model being the
control-effectiveness model of :mod:`impc.reallog.effectiveness` (unit mass and inertia:
specific force ``f = (0, 0, g_T u_T + c_T)`` in B, angular acceleration
``α = a_τ ⊙ u_{τ,k−d} + b_τ ⊙ u_{τ,k+1−d} + c_τ``, gyroscopic term neglected). For every
training period k, with ``ĩ`` the denoised samples:

* **rate** (rad/s): ``(ω̄_{k+1} − ω̄_k) − α_k Δt_k`` on period means of ``ĩ``; the means
  are detached (as :func:`impc.imperative.objectives.imu_next` detaches ``ω_{k+1}``: a network
  free to shape the rate it is compared on absorbs the torque model), so this term fits
  the torque gains only;
* **velocity** (m/s): the pre-integrated ``Δv_k`` of ``ĩ`` against the model's
  ``Σ_i ΔR_i f_k dt_i`` along the same rotation (``R_k`` and ``v_k`` cancel);
* **attitude** (rad): the pre-integrated ``ΔR_k`` of ``ĩ`` against
  ``Exp(ω_k Δt + ½ (a_τ + b_τ) ⊙ u_{τ,k−d} Δt² + ½ c_τ Δt²)``, ``ω_k`` the last denoised
  sample before the period (detached, the state ``x^I_k``).

Each term is weighted and passed through ``ρ`` of :class:`~impc.imperative.objectives.LossConfig`
(:func:`~impc.imperative.objectives.robust`). The gains start at the closed-form replay fit of
the raw samples (:func:`~impc.reallog.effectiveness.fit_gains`), the network at the identity
(zero last layer); Adam with cosine decay on a seeded subset of the pairs of the first
``1 − holdout_fraction`` of the periods per iteration (held-out periods never enter).
Deterministic given ``seed``.

Without ground truth the network can only lower what the model cannot predict from the
control (vibration, unmodelled torques), so the held-out errors are reported both against
the raw IMU (the gains' quality) and against the denoised IMU (self-consistency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from impc.dynamics.rotation import so3_exp
from impc.estimation.preintegration import preintegrate, rotation_error
from impc.imperative.denoiser import ImuDenoiser
from impc.imperative.objectives import LossConfig, robust
from impc.imperative.optim import NonFinite, Progress, fit
from impc.io.flight import FlightLog
from impc.reallog.config import RealReplayConfig
from impc.reallog.effectiveness import (
    EffectivenessConfig,
    EffectivenessSteps,
    Gains,
    fit_gains,
    one_step_errors,
    split_index,
    steps_from_log,
)
from impc.reallog.steps import (
    ImuTrack,
    Periods,
    imu_track,
    padded_dt,
    period_means,
    periods_between,
    preintegrate_periods,
)


@dataclass(frozen=True)
class ReplayData:
    """A log's IMU, its control periods and the raw period means (the gains-only fit's data)."""

    track: ImuTrack
    periods: Periods
    steps: EffectivenessSteps
    u: Tensor  # (S, 4) normalised control of each period
    dt_s: Tensor  # (S,) period durations, s


def replay_data(flight: FlightLog) -> ReplayData:
    """:class:`ReplayData` of a log with ``/imu`` and ``/control`` (LogError otherwise)."""
    steps = steps_from_log(flight)
    assert flight.control is not None
    track = imu_track(flight)
    periods, _ = periods_between(track.t_ns, flight.control.t_ns)
    return ReplayData(track, periods, steps, torch.from_numpy(steps.u),
                      torch.from_numpy(steps.dt_s))  # fmt: skip


class GainsModule(nn.Module):
    """The effectiveness gains as trainable tensors (``c_T`` frozen unless fitted)."""

    def __init__(self, init: Gains, fit_thrust_offset: bool) -> None:
        super().__init__()
        f64 = torch.float64
        self.thrust = nn.Parameter(torch.tensor(init.thrust, dtype=f64))
        self.thrust_offset = nn.Parameter(torch.tensor(init.thrust_offset, dtype=f64),
                                          requires_grad=fit_thrust_offset)  # fmt: skip
        self.taps = nn.Parameter(torch.tensor(init.torque_taps, dtype=f64))
        self.torque_offset = nn.Parameter(torch.tensor(init.torque_offset, dtype=f64))

    def gains(self) -> Gains:
        """The current values as :class:`Gains`."""
        with torch.no_grad():
            return Gains(float(self.thrust), float(self.thrust_offset),
                         self.taps.numpy().copy(), self.torque_offset.numpy().copy())  # fmt: skip


def _pairs(n_periods: int, delay: int, holdout_fraction: float) -> tuple[Tensor, int]:
    """Pair indices k (period k, k+1) and the number of training pairs (effectiveness split)."""
    k = torch.arange(delay, n_periods - 1)
    return k, split_index(int(k.shape[0]), holdout_fraction)


def _subset(p: Periods, k: Tensor) -> Periods:
    return Periods(p.index[k], p.valid[k], p.first[k], p.count[k])


def replay_terms(
    imu: Tensor, data: ReplayData, g: GainsModule, eff: EffectivenessConfig, k: Tensor
) -> dict[str, Tensor]:
    """Per-pair residuals (P, 3) of the module docstring for pairs ``k`` on samples ``imu``."""
    # imu: (n, 6); k: (P,) -> each (P, 3)
    d, p = eff.delay_steps, data.periods
    dt = data.dt_s[k].unsqueeze(-1)  # (P, 1)
    u0, u1 = data.u[k - d], data.u[k + 1 - d]
    sub, nxt = _subset(p, k), _subset(p, k + 1)
    omega0 = period_means(imu, sub)[:, :3].detach()  # (P, 3)
    omega1 = period_means(imu, nxt)[:, :3].detach()
    alpha = g.taps[:, 0] * u0[:, 1:] + g.taps[:, 1] * u1[:, 1:] + g.torque_offset
    e_rate = (omega1 - omega0) - alpha * dt
    pre = preintegrate_periods(imu, data.track.dt_s, sub)
    f_z = g.thrust * u0[:, 0] + g.thrust_offset  # (P,)
    f_b = torch.stack((torch.zeros_like(f_z), torch.zeros_like(f_z), f_z), -1)
    gyro = torch.where(sub.valid.unsqueeze(-1), imu[sub.index][..., :3],
                       torch.ones((), dtype=imu.dtype))  # fmt: skip
    f_win = f_b.unsqueeze(-2).expand_as(gyro)
    dv_model = preintegrate(gyro, f_win, padded_dt(data.track.dt_s, sub)).delta_v
    e_vel = pre.delta_v - dv_model
    omega_k = imu[(sub.first - 1).clamp(min=0), :3].detach()
    alpha_inst = g.taps.sum(-1) * u0[:, 1:] + g.torque_offset
    dT = pre.delta_t.unsqueeze(-1)
    R_model = so3_exp(omega_k * dT + 0.5 * alpha_inst * dT * dT)
    e_att = rotation_error(pre.delta_R, R_model)
    return {"attitude": e_att, "rate": e_rate, "velocity": e_vel}


def replay_loss(terms: dict[str, Tensor], cfg: LossConfig) -> tuple[Tensor, dict[str, float]]:
    """``mean_k Σ_j ρ(w_j ‖e_j‖)`` and each term's mean for the curves."""
    w = {"attitude": cfg.attitude_weight, "rate": cfg.rate_weight,
         "velocity": cfg.velocity_weight}  # fmt: skip
    total: Tensor | None = None
    parts: dict[str, float] = {}
    for name, e in terms.items():
        rho = robust(w[name] * torch.sqrt((e * e).sum(-1) + 1e-24), cfg.robust, cfg.huber_delta)
        term = rho.mean()
        parts[name] = float(term.detach())
        total = term if total is None else total + term
    assert total is not None
    return total, parts


@dataclass
class ReplayResult:
    """The trained network and gains, the denoised IMU and one row per iteration."""

    denoiser: ImuDenoiser
    gains: Gains
    imu: Tensor  # (n, 6) denoised samples (no grad)
    curves: list[dict[str, float]]


def train_replay(
    data: ReplayData,
    eff: EffectivenessConfig,
    cfg: RealReplayConfig,
    progress: Progress | None = None,
) -> ReplayResult:
    """Train denoiser and gains jointly on the training periods (module docstring).

    Raises:
        ValueError: a non-finite loss (names the iteration).
    """
    with torch.random.fork_rng():
        torch.manual_seed(cfg.seed)
        den = ImuDenoiser(cfg.denoiser)
    gm = GainsModule(fit_gains(data.steps, eff), eff.thrust_offset)
    k_all, n_train = _pairs(data.periods.n, eff.delay_steps, eff.holdout_fraction)
    k = k_all[:n_train]
    # the network sees only samples up to the end of the last training period (causal)
    last = int(data.periods.index[k[-1] + 1, -1]) + 1
    imu_train = data.track.imu[:last]
    gen = torch.Generator().manual_seed(cfg.seed)

    def loss_fn(it: int) -> tuple[Tensor, dict[str, float]]:
        kb = k
        if 0 < cfg.pairs_per_batch < n_train:
            kb = k[torch.randperm(n_train, generator=gen)[: cfg.pairs_per_batch].sort().values]
        return replay_loss(replay_terms(den(imu_train).imu, data, gm, eff, kb), cfg.loss)

    groups = [
        {"params": list(den.parameters()), "lr": cfg.lr_network},
        {"params": [p for p in gm.parameters() if p.requires_grad], "lr": cfg.lr_gains},
    ]
    curves = fit(groups, cfg.iterations, loss_fn, progress=progress,
                 metrics=lambda: {"thrust_gain_m_s2": float(gm.thrust.detach())},
                 stop=NonFinite("replay loss"))  # fmt: skip
    with torch.no_grad():
        imu = den(data.track.imu).imu
    return ReplayResult(den, gm.gains(), imu, curves)


def steps_with(data: ReplayData, imu: Tensor) -> EffectivenessSteps:
    """The log's effectiveness steps with the period means of ``imu`` (n, 6) instead."""
    with torch.no_grad():
        m = period_means(imu, data.periods).numpy()
    return EffectivenessSteps(data.steps.dt_s, data.steps.u, m[:, :3].copy(), m[:, 3:].copy())


def replay_report(
    data: ReplayData, result: ReplayResult, eff: EffectivenessConfig
) -> dict[str, object]:
    """Joint gains and held-out one-step errors against the raw and the denoised IMU."""
    corr = (result.imu - data.track.imu).numpy()
    g = result.gains
    return {
        "thrust_gain_m_s2": g.thrust,
        "thrust_offset_m_s2": g.thrust_offset,
        "torque_gain_rad_s2": g.torque.tolist(),
        "torque_taps_rad_s2": g.torque_taps.tolist(),
        "torque_offset_rad_s2": g.torque_offset.tolist(),
        "heldout_vs_raw_imu": one_step_errors(data.steps, g, eff),
        "heldout_vs_denoised_imu": one_step_errors(steps_with(data, result.imu), g, eff),
        "correction_rms": {
            "gyro_rad_s": float(np.sqrt((corr[:, :3] ** 2).sum(-1).mean())),
            "accel_m_s2": float(np.sqrt((corr[:, 3:] ** 2).sum(-1).mean())),
        },
        "final_loss": result.curves[-1]["loss"] if result.curves else math.nan,
    }


__all__ = [
    "GainsModule",
    "RealReplayConfig",
    "ReplayData",
    "ReplayResult",
    "replay_data",
    "replay_loss",
    "replay_report",
    "replay_terms",
    "steps_with",
    "train_replay",
]
