"""The trainer's state (parameters, network, Adam + cosine schedule, batch generator, curves)
and its fresh start; what :mod:`impc.imperative.checkpoint` saves and restores."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from impc.dynamics.params import RigidBodyParams
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.config import TrainerConfig
from impc.imperative.denoiser import ImuDenoiser
from impc.imperative.optim import adam_cosine


@dataclass
class TrainState:
    """Everything a checkpoint holds."""

    params: RigidBodyParams
    denoiser: ImuDenoiser | None
    optimizer: torch.optim.Adam
    scheduler: torch.optim.lr_scheduler.LRScheduler
    generator: torch.Generator
    iteration: int = 0
    curves: list[dict[str, float]] = field(default_factory=list)


def initial_vehicle(cfg: TrainerConfig, nominal: VehicleParams | None = None) -> VehicleParams:
    """The initial guess: the nominal vehicle scaled by the configured factors."""
    return (nominal or VehicleParams()).scaled(cfg.initial_mass_factor, cfg.initial_inertia_factor)


def make_state(cfg: TrainerConfig, nominal: VehicleParams | None = None) -> TrainState:
    """Fresh parameters, network (seeded init) and optimiser."""
    guess = initial_vehicle(cfg, nominal)
    params = RigidBodyParams(
        guess.mass_kg, guess.inertia_kgm2, learn_off_diagonal=cfg.learn_off_diagonal
    )
    params.requires_grad_(cfg.learns_params)
    den = None
    groups: list[dict[str, Any]] = []
    if cfg.learns_params:
        groups.append({"params": list(params.parameters()), "lr": cfg.lr_params})
    if cfg.uses_denoiser:
        with torch.random.fork_rng():
            torch.manual_seed(cfg.seed)
            den = ImuDenoiser(cfg.denoiser, start_bias_samples=cfg.network_start_bias_samples)
        groups.append({"params": list(den.parameters()), "lr": cfg.lr_network})
    opt, sched = adam_cosine(groups, cfg.iterations)
    gen = torch.Generator().manual_seed(cfg.seed)
    return TrainState(params, den, opt, sched, gen)


__all__ = ["TrainState", "initial_vehicle", "make_state"]
