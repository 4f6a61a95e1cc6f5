"""Nothing the project reads back runs code: checkpoints load weights-only, the PPO policy
is safetensors plus JSON, and a planted pickle payload is refused with a one-line error."""

from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from impc.baselines.ppo import PPOController, PPOTrainConfig, build_model, save_policy
from impc.baselines.ppo_env import OBS_SIZE, HoverVecEnv, PPOEnvConfig
from impc.baselines.ppo_store import LEGACY_FILE, WEIGHTS_FILE
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.imperative.trainer import TrainerConfig, load_checkpoint, make_state, save_checkpoint

TINY = PPOTrainConfig(total_timesteps=200, n_envs=4, n_steps=50, batch_size=100, n_epochs=1,
                      env=PPOEnvConfig(episode_s=1.0), eval_episodes=2, seed=3)  # fmt: skip


class _Payload:
    """Unpickling this object writes ``marker`` (what a hostile file would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        return (Path.write_text, (self.marker, "code ran"))


def _planted(path: Path, marker: Path, blob: dict[str, object]) -> None:
    torch.save({**blob, "payload": _Payload(marker)}, path)
    live = marker.with_name("live-" + marker.name)  # the payload is real: plain pickle runs it
    torch.save({"payload": _Payload(live)}, path.with_name("probe.pt"))
    torch.load(path.with_name("probe.pt"), weights_only=False)
    assert live.read_text() == "code ran"


def _one_line_naming(exc: pytest.ExceptionInfo[ImpcError], path: Path) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(str(path))
    return msg


def test_checkpoint_round_trips_weights_only_and_refuses_a_payload(tmp_path: Path) -> None:
    cfg = TrainerConfig(variant="impc", iterations=3)
    state = make_state(cfg)
    with torch.no_grad():
        next(iter(state.params.parameters())).add_(0.125)
    state.iteration, state.curves = 2, [{"iteration": 1.0, "loss": 3.5}]
    ckpt = tmp_path / "checkpoint.pt"
    save_checkpoint(state, ckpt)
    back = make_state(cfg)
    load_checkpoint(back, ckpt)  # weights_only=True reads everything the trainer writes
    assert back.iteration == 2
    assert back.curves == state.curves
    for a, b in zip(state.params.parameters(), back.params.parameters(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(back.generator.get_state(), state.generator.get_state())

    marker = tmp_path / "marker"
    _planted(ckpt, marker, torch.load(ckpt, weights_only=True))
    with pytest.raises(ImpcError, match="refused") as exc:
        load_checkpoint(make_state(cfg), ckpt)
    _one_line_naming(exc, ckpt)
    assert not marker.exists()
    ckpt.write_bytes(ckpt.read_bytes()[:100])  # truncated: a one-line error too
    with pytest.raises(ImpcError, match="damaged"):
        load_checkpoint(make_state(cfg), ckpt)


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, np.ndarray]:
    torch.manual_seed(0)
    model = build_model(TINY, HoverVecEnv(TINY.env, TINY.n_envs, TINY.seed))
    model.learn(200)
    folder = tmp_path_factory.mktemp("policy")
    save_policy(model, TINY, VehicleParams(), folder)
    obs = np.random.default_rng(5).uniform(-3.0, 3.0, (256, OBS_SIZE)).astype(np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    return folder, obs, np.asarray(actions)


def test_policy_folder_holds_no_pickle_and_acts_bit_identically(
    policy_dir: tuple[Path, np.ndarray, np.ndarray],
) -> None:
    folder, obs, before = policy_dir
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", WEIGHTS_FILE]
    assert folder.joinpath(WEIGHTS_FILE).read_bytes()[8:9] == b"{"  # safetensors JSON header
    after, _ = PPOController(folder).policy.predict(obs, deterministic=True)
    assert np.unique(before[:, 0]).size > 200  # actions that depend on the observation
    np.testing.assert_array_equal(after, before)  # bitwise, not approximately


def test_planted_pickle_in_a_policy_folder_is_refused(
    policy_dir: tuple[Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    folder = tmp_path / "ppo"
    shutil.copytree(policy_dir[0], folder)
    marker = tmp_path / "marker"
    weights = folder / WEIGHTS_FILE
    _planted(weights, marker, {})  # a pickle where the safetensors file should be
    with pytest.raises(ImpcError, match="not a safetensors") as exc:
        PPOController(folder)
    _one_line_naming(exc, weights)
    weights.unlink()  # the old SB3 layout: policy.zip (cloudpickle inside): never opened
    (folder / LEGACY_FILE).write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ImpcError, match="pickled stable-baselines3 policy refused") as exc:
        PPOController(folder)
    _one_line_naming(exc, folder / LEGACY_FILE)
    assert not marker.exists()
