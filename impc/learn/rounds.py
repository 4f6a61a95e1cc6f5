r"""On-policy rounds for the bi-level objective: fly with the current belief, train, repeat.

Logs flown with other parameters make the bi-level objective inexact (the re-solved MPC's
action is not the action the vehicle executed). Round r flies the training scenarios with
``MPCController(believed_r)``, where ``believed_r`` holds the parameters learned so far,
then continues training on those fresh logs; round 0 flies the initial guess.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.learn.dataset import StepData, build_steps
from impc.learn.trainer import TrainerConfig, TrainState, make_state, train
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.simulator import fly


def believed_vehicle(state: TrainState, nominal: VehicleParams) -> VehicleParams:
    """``nominal`` with the learned mass and inertia."""
    m, J = state.params()
    inertia = tuple(tuple(float(v) for v in row) for row in J.detach().tolist())
    return VehicleParams(**{**nominal.__dict__, "mass_kg": float(m), "inertia_kgm2": inertia})


def fly_steps(
    flights: Sequence[FlightSpec],
    believed: VehicleParams,
    truth: VehicleParams,
    sim_config: SimConfig | None = None,
    mpc_config: MPCConfig | None = None,
) -> StepData:
    """Fly ``flights`` with IMU+MPC believing ``believed`` and stack their steps."""
    res = fly(flights, MPCController(believed, mpc_config), truth, sim_config)
    meta = {"vehicle": {"mass_kg": truth.mass_kg, "inertia_kgm2": truth.inertia_kgm2}}
    logs = [flight_log(res, i, meta) for i in range(len(flights))]
    return build_steps(logs, [f"{f.scenario.name}_{f.seed}" for f in flights])


def train_rounds(
    flights: Sequence[FlightSpec],
    cfg: TrainerConfig,
    rounds: int,
    truth: VehicleParams,
    *,
    nominal: VehicleParams | None = None,
    sim_config: SimConfig | None = None,
    state: TrainState | None = None,
    on_round: Callable[[int, TrainState], None] | None = None,
) -> TrainState:
    """Alternate flying and training ``rounds`` times; each round trains ``cfg.iterations``.

    Args:
        flights: the training flights (scenario and seed), flown anew every round.
        cfg: trainer settings (objective ``bilevel`` is the point; ``replay`` also works).
        rounds: number of fly-then-train rounds (>= 1).
        truth: the true vehicle the simulator flies.
        nominal: vehicle the initial guess scales (default: the Iris).
        sim_config: simulator settings.
        state: continue from this state (e.g. the previous DVC ``foreach`` round's).
        on_round: called after each round with (round index, state).

    Returns:
        The state after the last round.
    """
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    nominal = nominal or VehicleParams()
    state = state or make_state(cfg, nominal)
    mpc_cfg = MPCConfig(horizon=cfg.mpc_horizon)
    for r in range(rounds):
        data = fly_steps(flights, believed_vehicle(state, nominal), truth, sim_config, mpc_cfg)
        fresh = make_state(cfg, nominal)  # new optimiser and schedule, learned values kept
        fresh.params.load_state_dict(state.params.state_dict())
        if fresh.denoiser is not None and state.denoiser is not None:
            fresh.denoiser.load_state_dict(state.denoiser.state_dict())
        fresh.curves = state.curves
        state = train(data, cfg, state=fresh, nominal=nominal)
        if on_round is not None:
            on_round(r, state)
    return state


__all__ = ["believed_vehicle", "fly_steps", "train_rounds"]
