"""Stage ``train_ppo``: the RL baseline, trained on the simulator (not from logs).

Reads section ``train_ppo`` (:class:`~impc.baselines.ppo.PPOTrainConfig`: budget, environment
with wind up to 10 m/s, seed) and ``paths.models_dir``; writes ``<models_dir>/ppo/`` atomically.
"""

from __future__ import annotations

from pathlib import Path

from impc.baselines.ppo import PPOTrainConfig, PPOTrainResult, train_ppo
from impc.stages.sections import Paths, load_stage

SECTION = "train_ppo"


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[PPOTrainConfig, Paths]:
    """Section ``train_ppo`` (with overrides) and :class:`Paths`."""
    return load_stage(PPOTrainConfig, params, SECTION, overrides)


def run(cfg: PPOTrainConfig, paths: Paths, progress: bool = True) -> PPOTrainResult:
    """Train and write ``<models_dir>/ppo/``."""
    return train_ppo(cfg, paths.models_dir / "ppo", progress=progress)


__all__ = ["SECTION", "load_config", "run"]
