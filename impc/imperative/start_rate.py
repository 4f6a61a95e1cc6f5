r"""The body rate the model's prediction starts from: the raw sample or the Kalman estimate.

The upper-level residual compares ``x^I_{k+1}`` with ``F_θ(x_k, u_k)``. With ``x_k`` the
controller's own estimate (rate = the gyro sample at ``t_k``) the residual carries that
sample's noise, which the logged ``u_k`` reacted to: a closed-loop errors-in-variables bias
on the inertia, decisive where torques only reject noise (hover flights: −20…−33 %).
``kalman`` starts the prediction from the steady-state Kalman rate instead
(:mod:`impc.estimation.rate_filter`, the prediction-error method): measured on 8 hover
flights with the true inertia at a fixed point of the fit, +1.6/−1.8/−2.8 % instead
of −22.7/−24.6/−32.6 % (docs/TRAINING.md). The target ``x^I_{k+1}`` is unchanged (its rate
is the raw sample at ``t_{k+1}``), and the bi-level lower level still re-solves the MPC from
what the controller saw (:func:`impc.imperative.objectives.bilevel_prediction`).

The filter is rerun with the current inertia (detached) at every loss evaluation (the
torques it reads are the data's, computed once per training run).
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.dynamics.state import OMEGA
from impc.estimation.rate_filter import filtered_rates
from impc.imperative.config import StartRate, StartRateConfig
from impc.imperative.dataset import StepData


def start_states(
    data: StepData,
    batch: StepData,
    x_k: Tensor,
    imu: Tensor,
    inertia_kgm2: Tensor,
    cfg: StartRateConfig,
    torque: Tensor | None = None,
) -> Tensor:
    """``x_k`` (S, 12) of ``batch`` with ``ω_B`` replaced by the Kalman rate at ``t_k``.

    ``data``: every step of the flights (the filter needs every period's torque); ``batch``:
    the steps of ``x_k`` (``data`` or a subset of it); ``imu`` (F, n_max, 6): the samples the
    filter reads; ``torque``: ``data.sample_torque()`` if already at hand (it is fixed per
    data set). A flight's first step keeps its rate (no sample before it). ``kind: sample``
    returns ``x_k``.
    """
    if cfg.kind == "sample":
        return x_k
    tau = data.sample_torque() if torque is None else torque
    z = filtered_rates(imu[..., :3], tau, inertia_kgm2, cfg.gain(data.dt_imu_s), data.dt_imu_s)
    prev = batch.sample_index[:, 0] - 1
    rate = z[batch.flight, prev.clamp(min=0)]
    out = x_k.detach().clone()
    out[:, OMEGA] = torch.where((prev >= 0)[:, None], rate, x_k[:, OMEGA].detach())
    return out


__all__ = ["StartRate", "StartRateConfig", "start_states"]
