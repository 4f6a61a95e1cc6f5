r"""Offline training of the variants (DESIGN §5) from logged steps.

* ``mpc_plus``: learnable :class:`~impc.dynamics.params.RigidBodyParams` (log-mass,
  Cholesky inertia) from the initial guess, classic integrator, objective ``replay`` or
  ``bilevel`` (:mod:`impc.imperative.objectives`).
* ``imu_plus``: the denoiser alone, supervised on ground-truth attitude and velocity
  increments (AirIMU); the parameters stay at the initial guess.
* ``imu_plus_start``: ``imu_plus`` on each flight's gyro less its start-of-flight bias
  (:mod:`impc.estimation.start_bias`; beside the paper's rows, issue 19).
* ``impc``: denoiser and parameters in one run, on decoupled paths (``impc_coupling``):

  - ``decoupled`` (default): the parameters see ``U`` of the objective on the *classic*
    samples (exactly ``mpc_plus``'s residual), so the network cannot absorb model error into
    the parameters' path; the network sees ``supervised_weight`` × the AirIMU supervision
    plus, from ``consistency_start`` × ``iterations`` on (the parameters have converged by
    then), ``consistency_weight`` × the dynamics-consistency residual: its denoised
    ``x^I_{k+1}`` against the replay prediction ``F_θ(x^I_k, u_k)`` with ``θ`` detached.
  - ``joint``: the paper's single objective, ``U`` through the denoised ``x^I_{k+1}`` for
    both plus the supervision (measured: the network bends its attitude increments towards
    the 50 %-off model early on; inertia and the held-out attitude error end worse).

  The one-step ``U`` is blind to a constant gyro correction (``x^I_k`` carries the same
  bias, detached, so it cancels in ``x^I_{k+1} − x_{k+1}``); the supervision is what lets
  the network learn the IMU unit's fixed turn-on bias. The per-flight part of the turn-on
  bias is unobservable from one flight's IMU and control alone (it cancels the same way).

Adam on every parameter, cosine learning-rate decay; each iteration uses all steps or a
seeded random subset (``steps_per_batch``), and the denoiser's supervision a seeded subset of
those (``network_steps_per_batch``: the network, the costly part, runs on its periods only;
the parameters' residual keeps every step, whose inertia a subset leaves 11 % off). Deterministic
given ``seed``.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import Tensor

from impc.control.mpc import MPC, MPCConfig
from impc.dynamics.params import RigidBodyParams
from impc.dynamics.rotation import euler_to_matrix
from impc.dynamics.state import EULER
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.estimation.preintegration import rotation_error
from impc.imperative.checkpoint import (
    StaleCheckpointError,
    load_checkpoint,
    run_key,
    save_checkpoint,
)
from impc.imperative.config import Coupling, Objective, TrainerConfig, Variant
from impc.imperative.dataset import StepData
from impc.imperative.objectives import (
    bilevel_prediction,
    imu_next,
    imu_states,
    replay_prediction,
    step_loss,
    supervised_loss,
)
from impc.imperative.optim import NonFinite, Progress, optimise
from impc.imperative.run_memo import RunMemo
from impc.imperative.start_rate import start_states
from impc.imperative.state import TrainState, initial_vehicle, make_state


def param_errors(params: RigidBodyParams, truth: VehicleParams | None) -> dict[str, float]:
    """Mass and inertia, and their relative errors vs ``truth`` (principal axes: diagonal)."""
    with torch.no_grad():
        m, J = params()
    out = {"mass_kg": float(m)} | {f"J{a}{a}_kgm2": float(J[i, i]) for i, a in enumerate("xyz")}
    if truth is not None:
        Jt = torch.tensor(truth.inertia_kgm2, dtype=torch.float64)
        out["mass_err"] = float(m) / truth.mass_kg - 1.0
        for i, a in enumerate("xyz"):
            out[f"J{a}{a}_err"] = float(J[i, i] / Jt[i, i]) - 1.0
    return out


def corrected_imu(
    state: TrainState, data: StepData, batch: StepData | None = None, memo: RunMemo | None = None
) -> Tensor:
    """The flights' IMU (F, n_max, 6), denoised when the variant has a denoiser.

    With ``batch``, only the samples of ``batch``'s periods go through the network (the
    others stay raw): for a loss that reads those periods only, the same values at the cost
    of the batch instead of every logged sample. ``memo``: the run's, whose whole-flight
    windows it reads instead of building them again.
    """
    net = state.denoiser
    if net is None:
        return data.imu
    if batch is None:
        out: Tensor = net(data.imu).imu
        return out
    F, n_max = data.imu.shape[:2]
    flat = torch.unique_consecutive(
        (batch.flight[:, None] * n_max + batch.sample_index).reshape(-1).sort().values
    )
    x, windows = net.flight_windows(data.imu) if memo is None else memo.flight_windows(net)
    raw = x.reshape(F * n_max, 6)
    fixed = net.correct(raw[flat], windows.reshape(F * n_max, -1)[flat]).imu
    return raw.index_copy(0, flat, fixed).reshape(F, n_max, 6)


def attitude_rmse_rad(data: StepData, imu: Tensor) -> float:
    """RMS attitude error (rad) at the control instants of ``imu`` integrated vs truth."""
    if data.truth_R is None:
        return math.nan
    with torch.no_grad():
        x = imu_states(data, imu)
        e = rotation_error(euler_to_matrix(x[:, EULER]), data.truth_R)
    return float(e.norm(dim=-1).pow(2).mean().sqrt())


def _prediction(
    cfg: TrainerConfig,
    x_k: Tensor,
    batch: StepData,
    params: RigidBodyParams,
    mpc: MPC | None,
    x_start: Tensor,
) -> Tensor:
    """The model's ``x_{k+1}`` from ``x_start``; the bi-level MPC re-solves from ``x_k``."""
    if cfg.objective == "bilevel":
        assert mpc is not None
        return bilevel_prediction(x_k, params, mpc, cfg.bilevel_gradient, x_start)
    return replay_prediction(x_start, batch.control, params, batch.dt_ctrl_s)


def _start(
    cfg: TrainerConfig, data: StepData, batch: StepData, x_k: Tensor, imu: Tensor,
    params: RigidBodyParams, memo: RunMemo | None,
) -> Tensor:  # fmt: skip
    """``x_k`` with the start rate of ``cfg.start_rate`` under the current (detached) inertia."""
    with torch.no_grad():
        J = params()[1]
    torque = None if memo is None else memo.sample_torque()
    return start_states(data, batch, x_k, imu, J, cfg.start_rate, torque)


def classic_targets(data: StepData) -> Tensor:
    """``x^I_{k+1}`` (S, 12) of the raw samples from the logged estimate: the target of the
    parameters' residual wherever the network is not in it (no gradient; fixed per dataset)."""
    with torch.no_grad():
        return imu_next(data, data.estimate, data.imu)


def batch_loss(
    cfg: TrainerConfig,
    state: TrainState,
    data: StepData,
    mpc: MPC | None,
    iteration: int | None = None,
    classic_next: Tensor | None = None,
    memo: RunMemo | None = None,
) -> tuple[Tensor, StepData]:
    """The loss of one iteration on a (sub)batch of steps, and the batch.

    ``iteration`` (default: ``state.iteration``) switches the ``impc`` consistency term on.
    ``classic_next``: :func:`classic_targets` of ``data`` if already computed (it does not
    change between iterations). ``memo``: the run's (:class:`RunMemo`), for what is the same
    at every iteration.
    """
    S = data.n_steps
    idx: Tensor | None = None
    if 0 < cfg.steps_per_batch < S:
        idx = torch.randperm(S, generator=state.generator)[: cfg.steps_per_batch].sort().values
        batch = data.subset(idx)
    else:
        batch = data

    def classic_target() -> tuple[Tensor, Tensor | None]:  # x^I_{k+1} of the raw samples
        if memo is not None and classic_next is None:  # and its attitude, both fixed
            x, R = memo.classic_next()
            return (x, R) if idx is None else (x[idx], R[idx])
        if classic_next is None:
            return classic_targets(batch), None
        return (classic_next if idx is None else classic_next[idx]), None

    net_batch = batch
    if state.denoiser is not None and 0 < cfg.network_steps_per_batch < batch.n_steps:
        pick = torch.randperm(batch.n_steps, generator=state.generator)
        net_batch = batch.subset(pick[: cfg.network_steps_per_batch].sort().values)
    it = state.iteration if iteration is None else iteration
    consistency = cfg.consistency_weight > 0 and it >= cfg.consistency_start * cfg.iterations
    decoupled = cfg.variant == "impc" and cfg.impc_coupling == "decoupled"
    periods_only = cfg.supervised_only or (decoupled and not consistency)
    # periods only: the network's samples enter the supervision alone (the parameters'
    # residual reads the raw ones), so only the batch's periods are corrected
    imu = corrected_imu(state, data, net_batch if periods_only else None, memo)
    sup = None
    if cfg.uses_denoiser and batch.truth is not None:
        sup = supervised_loss(net_batch, imu, cfg.loss).mean()
    if cfg.supervised_only:
        if sup is None:
            raise ImpcError(f"{cfg.variant} is supervised on ground truth; the logs have none")
        return sup, batch
    if decoupled:
        # parameters: mpc_plus's residual on the classic samples (no network in this path)
        x_c = batch.estimate
        x_s = _start(cfg, data, batch, x_c, data.imu, state.params, memo)
        x_pred_c = _prediction(cfg, x_c, batch, state.params, mpc, x_s)
        target_c, R_c = classic_target()
        loss = step_loss(target_c, x_pred_c, cfg.loss, R_c).mean()
        if consistency:
            x_k = imu_states(batch, imu)
            with torch.no_grad():
                x_s = _start(cfg, data, batch, x_k, imu, state.params, memo)
                x_pred = replay_prediction(x_s, batch.control, state.params, batch.dt_ctrl_s)
            cons = step_loss(imu_next(batch, x_k, imu), x_pred, cfg.loss).mean()
            loss = loss + cfg.consistency_weight * cons
    else:
        x_k = batch.estimate if state.denoiser is None else imu_states(batch, imu)
        x_s = _start(cfg, data, batch, x_k, imu.detach(), state.params, memo)
        x_pred = _prediction(cfg, x_k, batch, state.params, mpc, x_s)
        target, R_target = (classic_target() if state.denoiser is None else
                            (imu_next(batch, x_k, imu), None))  # fmt: skip
        loss = step_loss(target, x_pred, cfg.loss, R_target).mean()
    if sup is not None and cfg.supervised_weight > 0:
        loss = loss + cfg.supervised_weight * sup
    return loss, batch


def train(
    data: StepData,
    cfg: TrainerConfig,
    *,
    checkpoint: Path | None = None,
    progress: Progress | None = None,
    nominal: VehicleParams | None = None,
    state: TrainState | None = None,
    until: int | None = None,
) -> TrainState:
    """Train ``cfg.variant`` on ``data``; resume from ``checkpoint`` if it exists.

    Args:
        data: the logged steps.
        cfg: trainer settings.
        checkpoint: file for resumable checkpoints (None: none written).
        progress: called after each iteration with (done, total, last curve row).
        nominal: vehicle the initial guess scales (default: the Iris).
        state: continue from this state instead of a fresh one (on-policy rounds).
        until: stop after this many iterations in all (default ``cfg.iterations``): on-policy
            rounds run one schedule over every round and train each round's share of it.

    Returns:
        The final state (parameters, network, curves).

    Raises:
        ImpcError: a non-finite loss (the last good checkpoint is kept; message names the
            iteration), or imu_plus without ground truth.
    """
    torch.manual_seed(cfg.seed)
    key = ""
    if state is None:
        state = make_state(cfg, nominal)
        if checkpoint is not None:
            key = run_key(cfg, data, nominal)
            if checkpoint.is_file():
                try:
                    load_checkpoint(state, checkpoint, key=key)
                except StaleCheckpointError:  # another run's: start afresh, overwrite it
                    checkpoint.unlink()
    truth = data.true_vehicle()
    mpc = None
    if cfg.objective == "bilevel" and not cfg.supervised_only:
        mpc = MPC(nominal or VehicleParams(), MPCConfig(
            horizon=cfg.mpc_horizon, dt_s=data.dt_ctrl_s, warm_start=False))  # fmt: skip
    start, stop = state.iteration, cfg.iterations if until is None else min(until, cfg.iterations)
    run = state  # narrowed for the closures
    memo = RunMemo(data)  # the run's, dropped when it returns (not the network's)

    def on_row(row: dict[str, float]) -> None:
        run.iteration = int(row["iteration"])
        run.curves.append(row)
        if checkpoint is not None and (run.iteration % cfg.checkpoint_every == 0):
            save_checkpoint(run, checkpoint, key=key)
        if progress is not None:
            progress(run.iteration, stop, row)

    def where() -> str:
        if checkpoint is None:
            return ""
        return f"; last good checkpoint (iteration {run.iteration}) kept in {checkpoint}"

    optimise(
        state.optimizer,
        state.scheduler,
        range(start, stop),
        lambda it: (batch_loss(cfg, run, data, mpc, memo=memo)[0], {}),
        on_row,
        metrics=lambda: param_errors(run.params, truth),
        stop=NonFinite("loss", "batch", ImpcError, (RuntimeError, ValueError), where),
    )
    return state


__all__ = [
    "Coupling",
    "Objective",
    "TrainState",
    "TrainerConfig",
    "Variant",
    "attitude_rmse_rad",
    "batch_loss",
    "classic_targets",
    "corrected_imu",
    "initial_vehicle",
    "load_checkpoint",
    "make_state",
    "param_errors",
    "save_checkpoint",
    "train",
]
