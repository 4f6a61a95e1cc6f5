"""The PPO policy on disk without pickle: weights as safetensors, the network from JSON.

stable-baselines3's own format (``PPO.save``/``PPO.load``, a zip with cloudpickled
objects) runs code from the file when it is loaded, so a policy folder from someone else
could execute anything. Here the folder holds only

- ``policy.safetensors``: the actor-critic's ``state_dict`` (tensors, no code);
- the training config in ``config.json`` (written by :func:`impc.baselines.ppo.save_policy`),
  from which :func:`build_policy` rebuilds the same :class:`ActorCriticPolicy`: the
  hidden sizes, tanh activations, initial log σ, and the observation and action boxes of
  the environment config.

Loading refuses, with a one-line :class:`~impc.errors.ImpcError` naming the file, a folder
that has only the old pickled ``policy.zip``, a weights file that is not safetensors, and
weights that do not fit the rebuilt network.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from stable_baselines3.common.policies import ActorCriticPolicy

from impc.baselines.ppo_env import PPOEnvConfig, spaces
from impc.errors import ImpcError

WEIGHTS_FILE = "policy.safetensors"
LEGACY_FILE = "policy.zip"


def policy_kwargs(net_arch: tuple[int, ...], log_std_init: float) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of the project's policy (training and rebuild share them)."""
    arch = list(net_arch)
    return {
        "net_arch": {"pi": arch, "vf": arch},
        "activation_fn": torch.nn.Tanh,
        "log_std_init": log_std_init,
    }


def build_policy(
    env: PPOEnvConfig, net_arch: tuple[int, ...], log_std_init: float
) -> ActorCriticPolicy:  # fmt: skip
    """A fresh CPU :class:`ActorCriticPolicy` with the layout training uses (eval mode)."""
    obs_space, act_space = spaces(env)
    policy = ActorCriticPolicy(
        obs_space, act_space, lambda _: 0.0, **policy_kwargs(net_arch, log_std_init)
    )
    policy.set_training_mode(False)
    return policy.to("cpu")


def save_weights(policy: ActorCriticPolicy, folder: Path) -> None:
    """Write the policy's tensors to ``folder / policy.safetensors`` (sorted, contiguous)."""
    state = {k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items()}
    save_file(state, str(Path(folder) / WEIGHTS_FILE))


def load_policy(
    folder: Path, env: PPOEnvConfig, net_arch: tuple[int, ...], log_std_init: float
) -> ActorCriticPolicy:  # fmt: skip
    """Rebuild the network from its config and fill it from ``policy.safetensors``.

    Args:
        folder: a policy folder written by :func:`impc.baselines.ppo.train_ppo`.
        env, net_arch, log_std_init: from the folder's ``config.json``.

    Returns:
        The policy in eval mode; ``predict(obs, deterministic=True)`` gives the actions
        the trained model gave.

    Raises:
        ImpcError: no weights file (or only a pickled ``policy.zip``, never opened), a file
            that is not safetensors, or weights that do not fit the network.
    """
    path = Path(folder) / WEIGHTS_FILE
    legacy = Path(folder) / LEGACY_FILE
    if not path.is_file():
        if legacy.exists():
            raise ImpcError(
                "pickled stable-baselines3 policy refused (loading it could run code); "
                "retrain with this version to get policy.safetensors",
                legacy,
            )
        raise ImpcError("missing PPO policy weights", path)
    try:
        state = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ImpcError(f"not a safetensors weights file ({exc})", path) from None
    policy = build_policy(env, net_arch, log_std_init)
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ImpcError(f"weights do not fit the configured network ({first})", path) from None
    return policy


__all__ = [
    "LEGACY_FILE",
    "WEIGHTS_FILE",
    "build_policy",
    "load_policy",
    "policy_kwargs",
    "save_weights",
]
