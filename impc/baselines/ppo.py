"""The PPO baseline (paper §4.1): train stable-baselines3 PPO on the simulator, fly the result.

:func:`train_ppo` trains on :class:`~impc.baselines.ppo_env.HoverVecEnv` (random initial
attitude, wind up to 10 m/s) and writes, atomically, to ``out_dir``:

- ``policy.safetensors``: the actor-critic's weights (no pickle:
  :mod:`impc.baselines.ppo_store`); ``config.json``: the training config, the vehicle and the
  package versions (what :class:`PPOController` needs to rebuild the network and the maps);
- ``learning_curve.csv`` (one row per rollout: ``env_steps, mean_episode_reward,
  lost_fraction, mean_final_tilt_deg, episodes``) and ``learning_curve.png``;
- ``summary.json``: final performance, wall time, env steps/s, and the wall time and env
  steps at which the smoothed reward first came within ``near_final_frac`` of its final
  value (the project compares PPO and iMPC training time by this ratio).

:class:`PPOController` loads such a folder and flies like any controller of
:func:`impc.sim.simulator.fly`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
import stable_baselines3
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import Tensor

from impc.baselines.config import PPOTrainConfig
from impc.baselines.ppo_env import ACT_SIZE, HoverVecEnv, PPOEnvConfig, action_to_wrench, observe
from impc.baselines.ppo_store import WEIGHTS_FILE, load_policy, policy_kwargs, save_weights
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.io.atomic import atomic_dir
from impc.sim.config import SimConfig

POLICY_FILE = WEIGHTS_FILE
CONFIG_FILE = "config.json"
CURVE_CSV = "learning_curve.csv"
CURVE_PNG = "learning_curve.png"
SUMMARY_FILE = "summary.json"
CURVE_COLUMNS = (
    "env_steps",
    "mean_episode_reward",
    "lost_fraction",
    "mean_final_tilt_deg",
    "episodes",
)
Policy = Callable[[npt.NDArray[np.float32]], npt.NDArray[np.float32]]
"""Observations (B, 15) -> normalised actions (B, 4)."""


@dataclass(frozen=True)
class EvalStats:
    """Mean over held-out episodes: return, fraction lost, final true tilt (degrees)."""

    mean_reward: float
    lost_fraction: float
    mean_final_tilt_deg: float


@dataclass(frozen=True)
class PPOTrainResult:
    """What a training run produced (also in ``summary.json``).

    Attributes:
        out_dir: the output folder.
        env_steps: env steps trained (control periods, all flights).
        wall_s: training wall time, s (PPO ``learn`` only).
        env_steps_per_s: ``env_steps / wall_s``.
        final_mean_reward: smoothed mean episode reward at the end of training.
        steps_to_final: env steps at which the smoothed reward first came within
            ``near_final_frac`` of the final value.
        wall_s_to_final: wall time at that point, s.
        eval_policy: the deterministic policy on the held-out episodes.
        eval_random: uniformly random actions on the same episodes.
    """

    out_dir: Path
    env_steps: int
    wall_s: float
    env_steps_per_s: float
    final_mean_reward: float
    steps_to_final: int
    wall_s_to_final: float
    eval_policy: EvalStats
    eval_random: EvalStats


class _CurveCallback(BaseCallback):
    """Collects finished episodes per rollout into learning-curve rows; updates a bar."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, float]] = []
        self._episodes: list[dict[str, Any]] = []
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        self._episodes += [i["episode"] for i in self.locals["infos"] if "episode" in i]
        return True

    def _on_rollout_end(self) -> None:
        if not self._episodes:
            return
        eps, self._episodes = self._episodes, []
        self.rows.append(
            {
                "env_steps": float(self.num_timesteps),
                "wall_s": time.perf_counter() - self._t0,
                "mean_episode_reward": float(np.mean([e["r"] for e in eps])),
                "lost_fraction": float(np.mean([e["lost"] for e in eps])),
                "mean_final_tilt_deg": float(np.mean([e["tilt_deg"] for e in eps])),
                "episodes": float(len(eps)),
            }
        )


def time_to_final(
    rewards: npt.ArrayLike, window: int, frac: float
) -> tuple[int, float]:  # fmt: skip
    """First row at which the smoothed curve comes within ``frac`` of its final value.

    Args:
        rewards: (n,) mean episode reward per learning-curve row.
        window: trailing moving-average window, rows.
        frac: tolerance relative to ``|final|``.

    Returns:
        ``(row index, final smoothed value)``.
    """
    r = np.asarray(rewards, dtype=np.float64)
    if r.size == 0:
        raise ValueError("time_to_final: empty learning curve")
    c = np.cumsum(np.insert(r, 0, 0.0))
    lo = np.maximum(np.arange(1, r.size + 1) - window, 0)
    smooth = (c[1:] - c[lo]) / (np.arange(1, r.size + 1) - lo)
    final = float(smooth[-1])
    hit = np.flatnonzero(smooth >= final - frac * abs(final))
    return int(hit[0]), final


def evaluate(
    policy: Policy,
    env_config: PPOEnvConfig,
    seed: int,
    n_episodes: int,
    vehicle: VehicleParams | None = None,
    sim_config: SimConfig | None = None,
) -> EvalStats:
    """Fly episodes ``0..n_episodes-1`` of training seed ``seed`` under ``policy``, one batch."""
    env = HoverVecEnv(env_config, n_episodes, seed, vehicle, sim_config)
    obs = env.reset()
    while True:
        obs, _, done, infos = env.step(policy(obs))
        if done[0]:
            eps = [i["episode"] for i in infos]
            return EvalStats(
                mean_reward=float(np.mean([e["r"] for e in eps])),
                lost_fraction=float(np.mean([e["lost"] for e in eps])),
                mean_final_tilt_deg=float(np.mean([e["tilt_deg"] for e in eps])),
            )


def random_policy(seed: int) -> Policy:
    """Uniform actions in [−1, 1]⁴ from a seeded generator (the reference a policy must beat)."""
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.0, 1.0, (obs.shape[0], ACT_SIZE)).astype(np.float32)


def model_policy(model: PPO | ActorCriticPolicy) -> Policy:
    """The deterministic (mean) action of an SB3 model or of its policy network."""
    return lambda obs: np.asarray(model.predict(obs, deterministic=True)[0], dtype=np.float32)


def build_model(config: PPOTrainConfig, env: HoverVecEnv) -> PPO:
    """An untrained, seeded SB3 PPO on ``env`` with the config's hyper-parameters.

    Its logger writes nowhere: SB3's default (``verbose=0``) still creates an empty
    ``SB3-<date-time>`` folder in the temporary directory at every ``learn``.
    """
    model = PPO(
        "MlpPolicy",
        env,
        learning_rate=config.learning_rate,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
        clip_range=config.clip_range,
        ent_coef=config.ent_coef,
        vf_coef=config.vf_coef,
        max_grad_norm=config.max_grad_norm,
        policy_kwargs=policy_kwargs(config.net_arch, config.log_std_init),
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def _write_curve(rows: list[dict[str, float]], csv_path: Path, png_path: Path, mark: int) -> None:
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(CURVE_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: int(r[k]) if k in ("env_steps", "episodes") else r[k]
                        for k in CURVE_COLUMNS})  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["env_steps"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot(steps, [r["mean_episode_reward"] for r in rows], color="C0", label="mean return")
    ax.axvline(steps[mark], color="C2", ls="--", label="reached final")
    ax.set_xlabel("env steps (20 ms control periods)")
    ax.set_ylabel("mean episode reward")
    ax2 = ax.twinx()
    ax2.plot(steps, [r["lost_fraction"] for r in rows], color="C3", alpha=0.6, label="lost")
    ax2.set_ylabel("fraction lost", color="C3")
    ax2.set_ylim(0.0, 1.0)
    ax.legend(loc="lower right")
    ax.set_title("PPO hover training")
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)


def save_policy(model: PPO, config: PPOTrainConfig, vehicle: VehicleParams, folder: Path) -> None:
    """Write ``policy.safetensors`` and ``config.json`` (what :class:`PPOController` loads)."""
    folder = Path(folder)
    save_weights(model.policy, folder)
    meta = {
        "train": config.model_dump(mode="json"),
        "vehicle": vehicle.model_dump(),
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__,
            "torch": torch.__version__,
        },
    }
    (folder / CONFIG_FILE).write_text(json.dumps(meta, indent=2), encoding="utf-8")


def train_ppo(
    config: PPOTrainConfig,
    out_dir: Path,
    progress: bool = True,
    *,
    vehicle: VehicleParams | None = None,
    sim_config: SimConfig | None = None,
) -> PPOTrainResult:
    """Train PPO on the simulator and write the policy, config, curve and summary.

    Same seed, same config, same thread count -> the same policy weights.

    Args:
        config: the run.
        out_dir: output folder, replaced atomically (pipeline: ``datasets/models/ppo/``).
        progress: show SB3's rich progress bar.
        vehicle: the true vehicle (default Iris).
        sim_config: simulator settings (default: the paper's).

    Returns:
        The run's figures (also in ``summary.json``).
    """
    vehicle = vehicle or VehicleParams()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        env = HoverVecEnv(config.env, config.n_envs, config.seed, vehicle, sim_config)
        model = build_model(config, env)
        curve = _CurveCallback()
        t0 = time.perf_counter()
        model.learn(config.total_timesteps, callback=curve, progress_bar=progress)
        wall = time.perf_counter() - t0
        steps = int(model.num_timesteps)
        rows = curve.rows
        if not rows:
            raise ValueError(
                f"total_timesteps={config.total_timesteps} finishes no episode "
                f"(one batch needs {env.sim.n_ctrl if env.sim else '?'} steps per env)"
            )
        mark, final = time_to_final(
            [r["mean_episode_reward"] for r in rows], config.smooth_rollouts, config.near_final_frac
        )
        ev = (config.env, config.eval_seed, config.eval_episodes, vehicle, sim_config)
        result = PPOTrainResult(
            out_dir=Path(out_dir),
            env_steps=steps,
            wall_s=wall,
            env_steps_per_s=steps / wall,
            final_mean_reward=final,
            steps_to_final=int(rows[mark]["env_steps"]),
            wall_s_to_final=rows[mark]["wall_s"],
            eval_policy=evaluate(model_policy(model), *ev),
            eval_random=evaluate(random_policy(config.eval_seed), *ev),
        )
        with atomic_dir(Path(out_dir)) as tmp:
            save_policy(model, config, vehicle, tmp)
            _write_curve(rows, tmp / CURVE_CSV, tmp / CURVE_PNG, mark)
            # Wall-clock figures stay out of the artifact (same seed, same bytes); the
            # training-time comparison is benchmarks/train_time_bench.py.
            timing = ("out_dir", "wall_s", "env_steps_per_s", "wall_s_to_final")
            summary = {k: v for k, v in dataclasses.asdict(result).items() if k not in timing}
            (tmp / SUMMARY_FILE).write_text(json.dumps(summary, indent=2), encoding="utf-8")
        return result
    finally:
        torch.set_num_threads(threads)


def _vehicle_from_json(d: dict[str, Any]) -> VehicleParams:
    d = dict(d)
    d["inertia_kgm2"] = tuple(tuple(float(v) for v in row) for row in d["inertia_kgm2"])
    return VehicleParams(**d)


class PPOController:
    """A trained PPO policy as a :class:`~impc.sim.simulator.Controller` (deterministic).

    The hover reference position is the first estimate after :meth:`reset` (flights start
    at rest at their reference). Actions map to wrenches around the *training* vehicle's
    hover thrust, as in training.

    Args:
        model_dir: a folder written by :func:`train_ppo`.

    Raises:
        ImpcError: the folder's config or weights cannot be read (a pickled ``policy.zip``
            is refused unopened).
    """

    def __init__(self, model_dir: Path) -> None:
        model_dir = Path(model_dir)
        try:
            meta = json.loads((model_dir / CONFIG_FILE).read_text(encoding="utf-8"))
            self.config = PPOTrainConfig.model_validate(meta["train"])
            self.vehicle = _vehicle_from_json(meta["vehicle"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ImpcError(
                f"bad PPO config ({type(exc).__name__})", model_dir / CONFIG_FILE
            ) from None
        self.policy = load_policy(
            model_dir, self.config.env, self.config.net_arch, self.config.log_std_init
        )
        self._r0: npt.NDArray[np.float64] | None = None

    def reset(self, batch: int) -> None:
        """Forget the reference position (taken again at the next call)."""
        self._r0 = None

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Wrench ``[T, τ]`` (B, 4), float64, from estimates x^I (B, 12)."""
        # x_est: (B, 12)
        x = x_est.detach().to(torch.float64).cpu().numpy()
        if self._r0 is None or self._r0.shape[0] != x.shape[0]:
            self._r0 = x[:, 0:3].copy()
        action, _ = self.policy.predict(observe(x, self._r0, self.config.env), deterministic=True)
        return torch.from_numpy(action_to_wrench(action, self.config.env, self.vehicle))


__all__ = [
    "CURVE_COLUMNS",
    "EvalStats",
    "PPOController",
    "PPOTrainConfig",
    "PPOTrainResult",
    "build_model",
    "evaluate",
    "model_policy",
    "random_policy",
    "save_policy",
    "time_to_final",
    "train_ppo",
]
