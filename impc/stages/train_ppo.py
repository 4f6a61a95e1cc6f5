"""Stage ``train --variant ppo``: the RL baseline, trained on the simulator (not from logs).

Reads section ``ppo`` (:class:`~impc.baselines.ppo.PPOTrainConfig`: budget, environment with wind
up to 10 m/s, seed) and ``paths.models_dir``; writes ``<models_dir>/ppo/`` atomically.
"""

from __future__ import annotations

from pathlib import Path

from impc.baselines.ppo import PPOTrainConfig, PPOTrainResult, train_ppo
from impc.config import load_section
from impc.stages.sections import PPOPaths


def load_config(
    params: Path, overrides: list[str] | None = None
) -> tuple[PPOTrainConfig, PPOPaths]:
    """Sections ``ppo`` (with overrides) and ``paths``."""
    return load_section(PPOTrainConfig, params, "ppo", overrides), load_section(
        PPOPaths, params, "paths"
    )


def run(cfg: PPOTrainConfig, paths: PPOPaths, progress: bool = True) -> PPOTrainResult:
    """Train and write ``<models_dir>/ppo/``."""
    return train_ppo(cfg, paths.models_dir / "ppo", progress=progress)


__all__ = ["PPOPaths", "load_config", "run"]
