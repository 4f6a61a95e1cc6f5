r"""On-policy rounds: fly with the current belief, train on those flights, repeat.

The bi-level objective compares ``x^I_{k+1}`` with the model's prediction after the action
the MPC re-solves from ``x^I_k`` with the current ``θ``. That is the action the vehicle
executed only when the log was flown with ``θ`` itself (on-policy). Offline, a round r
flies fresh flights with ``MPCController(θ_r)`` (the parameters learned so far) and then
trains ``iterations_per_round`` steps on them; the paper's online scheme is the limit of
one iteration per round. One optimiser and one learning-rate schedule run across all rounds
(``TrainerConfig.iterations`` = rounds × iterations per round), so the rounds are one
training run whose data is renewed, not restarts.

Why several iterations per round fail with ``bilevel_gradient: first_order``: the gradient
holds the re-solved action fixed, and is the replay gradient only while ``θ`` equals the
flown ``θ_r`` (measured: the re-solved action matches the logged one to 1e-5 N there); once
``θ`` has moved inside a round the residual no longer vanishes at the truth (docs/TRAINING.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.config import RoundsConfig
from impc.imperative.dataset import StepData, build_steps
from impc.imperative.trainer import TrainerConfig, TrainState, make_state, train
from impc.scale.executor import Executor, LocalExecutor
from impc.scale.jobs import MPCBatch, fly_mpc_batch
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import Scenario


def round_seeds(seed: int, round_index: int, n: int) -> list[int]:
    """Seeds of round ``round_index``'s ``n`` flights (disjoint streams per round)."""
    ss = np.random.SeedSequence([seed, 3, round_index])  # 3: no clash with generate's splits
    return [int(s) for s in ss.generate_state(n, dtype=np.uint32)]


def round_flights(cfg: RoundsConfig, scenarios: Sequence[Scenario], r: int) -> list[FlightSpec]:
    """The flights of round ``r``: ``flights_per_scenario`` of each scenario."""
    n = cfg.flights_per_scenario
    seeds = round_seeds(cfg.seed, r, n * len(scenarios))
    return [FlightSpec(sc, seeds[i * n + j]) for i, sc in enumerate(scenarios) for j in range(n)]


def believed_vehicle(state: TrainState, nominal: VehicleParams) -> VehicleParams:
    """``nominal`` with the learned mass and inertia."""
    with torch.no_grad():
        m, J = state.params()
    inertia = tuple(tuple(float(v) for v in row) for row in J.detach().tolist())
    return VehicleParams(**{**nominal.__dict__, "mass_kg": float(m), "inertia_kgm2": inertia})


def fly_steps(
    flights: Sequence[FlightSpec],
    believed: VehicleParams,
    truth: VehicleParams,
    sim_config: SimConfig | None = None,
    mpc_config: MPCConfig | None = None,
    executor: Executor | None = None,
) -> StepData:
    """Fly ``flights`` with IMU+MPC believing ``believed`` and stack their steps.

    The flights are one shard (one batch, as they always were), flown on ``executor``
    (default: this process): a round's flights need the previous round's training, so the
    rounds themselves stay serial.
    """
    job = MPCBatch(tuple(flights), believed, mpc_config or MPCConfig(), truth,
                   sim_config or SimConfig())  # fmt: skip
    (res,) = (executor or LocalExecutor()).map(fly_mpc_batch, [job])
    meta = {"vehicle": {"mass_kg": truth.mass_kg, "inertia_kgm2": truth.inertia_kgm2}}
    logs = [flight_log(res, i, meta) for i in range(len(flights))]
    return build_steps(logs, [f"{f.scenario.name}_{f.seed}" for f in flights])


RoundHook = Callable[[int, VehicleParams, TrainState], None]


def train_rounds(
    cfg: RoundsConfig,
    trainer: TrainerConfig,
    scenarios: Sequence[Scenario],
    truth: VehicleParams,
    *,
    nominal: VehicleParams | None = None,
    sim_config: SimConfig | None = None,
    state: TrainState | None = None,
    start_round: int = 0,
    on_round: RoundHook | None = None,
    executor: Executor | None = None,
) -> TrainState:
    """Alternate flying and training for ``cfg.rounds`` rounds (module docstring).

    Args:
        cfg: rounds, flights per round and iterations per round.
        trainer: trainer settings; its ``iterations`` is replaced by rounds × per round.
        scenarios: the scenarios each round flies.
        truth: the true vehicle the simulator flies.
        nominal: vehicle the initial guess scales (default: the Iris).
        sim_config: simulator settings (noise).
        state: continue from this state (a checkpoint written after round ``start_round-1``).
        start_round: first round to fly.
        on_round: called after each round with (round, vehicle it flew, state).
        executor: where each round's flights are flown (default: this process).

    Returns:
        The state after the last round.
    """
    nominal = nominal or VehicleParams()
    tc = rounds_trainer(cfg, trainer)
    state = state or make_state(tc, nominal)
    mpc_cfg = MPCConfig(horizon=tc.mpc_horizon)
    for r in range(start_round, cfg.rounds):
        flown = believed_vehicle(state, nominal)
        data = fly_steps(round_flights(cfg, scenarios, r), flown, truth, sim_config, mpc_cfg,
                         executor)  # fmt: skip
        state = train(data, tc, state=state, nominal=nominal,
                      until=(r + 1) * cfg.iterations_per_round)  # fmt: skip
        if on_round is not None:
            on_round(r, flown, state)
    return state


def rounds_trainer(cfg: RoundsConfig, trainer: TrainerConfig) -> TrainerConfig:
    """``trainer`` with one schedule over every round's iterations."""
    total = cfg.rounds * cfg.iterations_per_round
    return TrainerConfig.model_validate(trainer.model_dump() | {"iterations": total})


__all__ = [
    "RoundHook",
    "RoundsConfig",
    "believed_vehicle",
    "fly_steps",
    "round_flights",
    "round_seeds",
    "rounds_trainer",
    "train_rounds",
]
