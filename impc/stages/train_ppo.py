"""Stage ``train_ppo``: the RL baseline, trained on the simulator (not from logs).

Reads section ``train_ppo`` (:class:`~impc.baselines.ppo.PPOTrainConfig`: budget, environment
with wind up to 10 m/s, seed), ``paths.vehicle_file`` (the vehicle it trains on) and
``paths.models_dir``; writes ``<models_dir>/ppo/`` atomically.
"""

from __future__ import annotations

from pathlib import Path

from impc.baselines.ppo import PPOTrainConfig, PPOTrainResult, train_ppo
from impc.sim.config import SimConfig
from impc.sim.vehicle_file import load_vehicle
from impc.stages.sections import Paths, load_stage

SECTION = "train_ppo"


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[PPOTrainConfig, Paths]:
    """Section ``train_ppo`` (with overrides) and :class:`Paths` (the vehicle file checked)."""
    cfg, paths = load_stage(PPOTrainConfig, params, SECTION, overrides)
    load_vehicle(paths.vehicle_file)
    return cfg, paths


def run(cfg: PPOTrainConfig, paths: Paths, progress: bool = True) -> PPOTrainResult:
    """Train on the vehicle of ``paths.vehicle_file`` and write ``<models_dir>/ppo/``."""
    vehicle = load_vehicle(paths.vehicle_file)
    return train_ppo(cfg, paths.models_dir / "ppo", progress=progress, vehicle=vehicle.airframe,
                     sim_config=SimConfig(imu=vehicle.imu))  # fmt: skip


__all__ = ["SECTION", "load_config", "run"]
