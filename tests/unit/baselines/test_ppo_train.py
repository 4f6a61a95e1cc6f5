"""PPO training: it learns on a tiny budget, is deterministic, and its controller round-trips."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from pydantic import ValidationError
from safetensors.torch import load_file

from impc.baselines.ppo import (
    CURVE_COLUMNS,
    PPOController,
    PPOTrainConfig,
    PPOTrainResult,
    build_model,
    evaluate,
    model_policy,
    random_policy,
    save_policy,
    time_to_final,
    train_ppo,
)
from impc.baselines.ppo_env import HoverVecEnv, PPOEnvConfig, action_to_wrench, observe
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario
from impc.sim.simulator import fly

torch.set_num_threads(1)
# 16 flights x 150 steps per rollout, 15 rollouts: ~6 s of training on one core.
LEARN = PPOTrainConfig(total_timesteps=36_000, n_envs=16, seed=0, eval_episodes=16)
TINY = PPOTrainConfig(
    total_timesteps=400,
    n_envs=4,
    n_steps=50,
    batch_size=100,
    n_epochs=2,
    env=PPOEnvConfig(episode_s=1.0),
    eval_episodes=2,
    seed=3,
)


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> tuple[PPOTrainResult, Path]:
    out = tmp_path_factory.mktemp("ppo") / "model"
    return train_ppo(LEARN, out, progress=False), out


def test_short_training_beats_random_and_untrained(
    learned: tuple[PPOTrainResult, Path],
) -> None:
    result, out = learned
    # Both on the same held-out episodes (eval seed 10000, episodes 0..15).
    assert result.eval_random.lost_fraction == 1.0
    assert result.eval_random.mean_reward < 10.0
    assert result.eval_policy.mean_reward > result.eval_random.mean_reward + 50.0
    assert result.eval_policy.lost_fraction <= 0.125
    untrained = build_model(LEARN, HoverVecEnv(LEARN.env, LEARN.n_envs, LEARN.seed))
    before = evaluate(model_policy(untrained), LEARN.env, LEARN.eval_seed, LEARN.eval_episodes)
    assert result.eval_policy.mean_reward > before.mean_reward + 20.0
    assert result.eval_policy.mean_final_tilt_deg < before.mean_final_tilt_deg - 10.0
    # The same policy reloaded from disk scores the same.
    ctrl = PPOController(out)
    again = evaluate(model_policy(ctrl.policy), LEARN.env, LEARN.eval_seed, LEARN.eval_episodes)
    assert again == result.eval_policy


def test_outputs_curve_and_summary(learned: tuple[PPOTrainResult, Path]) -> None:
    result, out = learned
    assert {p.name for p in out.iterdir()} == {
        "policy.safetensors",
        "config.json",
        "learning_curve.csv",
        "learning_curve.png",
        "summary.json",
    }
    with (out / "learning_curve.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CURVE_COLUMNS
    assert [int(r["env_steps"]) for r in rows] == [2400 * (i + 1) for i in range(15)]
    assert all(int(r["episodes"]) == 16 for r in rows)

    def mean(key: str, part: list[dict[str, str]]) -> float:
        return float(np.mean([float(r[key]) for r in part]))

    # Exploring (σ = e⁻¹ on every action) it first loses nearly all flights, then few.
    first, last = rows[:3], rows[-3:]
    assert mean("lost_fraction", first) >= 0.9
    assert mean("lost_fraction", last) <= 0.2
    assert mean("mean_episode_reward", last) > mean("mean_episode_reward", first) + 15.0
    assert mean("mean_final_tilt_deg", last) < mean("mean_final_tilt_deg", first) - 20.0
    assert result.env_steps == 36_000
    assert 0 < result.steps_to_final <= result.env_steps
    assert result.wall_s_to_final <= result.wall_s
    assert result.env_steps_per_s == pytest.approx(result.env_steps / result.wall_s)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["final_mean_reward"] == pytest.approx(result.final_mean_reward)
    assert summary["eval_policy"]["mean_reward"] == pytest.approx(result.eval_policy.mean_reward)
    meta = json.loads((out / "config.json").read_text())
    assert PPOTrainConfig.model_validate(meta["train"]) == LEARN
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _weights(folder: Path) -> dict[str, torch.Tensor]:
    return load_file(str(folder / "policy.safetensors"))


def test_same_seed_same_weights(tmp_path: Path) -> None:
    a = train_ppo(TINY, tmp_path / "a", progress=False)
    b = train_ppo(TINY, tmp_path / "b", progress=False)
    c = train_ppo(TINY.model_copy(update={"seed": 4}), tmp_path / "c", progress=False)
    wa, wb, wc = _weights(tmp_path / "a"), _weights(tmp_path / "b"), _weights(tmp_path / "c")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    assert a.final_mean_reward == b.final_mean_reward != c.final_mean_reward
    assert a.eval_policy == b.eval_policy
    for name in ("policy.safetensors", "config.json", "learning_curve.csv", "summary.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_controller_round_trip(tmp_path: Path) -> None:
    vehicle = VehicleParams()
    env = HoverVecEnv(TINY.env, TINY.n_envs, TINY.seed)
    model = build_model(TINY, env)
    model.learn(200)
    save_policy(model, TINY, vehicle, tmp_path)
    ctrl = PPOController(tmp_path)
    ctrl.reset(3)
    x = np.zeros((3, 12))
    x[:, 0:3] = np.array([[0.0, 0, 10], [1, 2, 5], [0, 0, 10]])
    x[:, 3:6] = np.radians([[20, -15, 10], [5, 0, -30], [0, 0, 0]])
    x[:, 9:12] = np.array([[1, -2, 0.5], [0, 0, 0], [0.1, 0, 0]])
    got = ctrl(0.0, torch.from_numpy(x))
    action, _ = model.predict(observe(x, x[:, 0:3], TINY.env), deterministic=True)
    np.testing.assert_array_equal(got.numpy(), action_to_wrench(action, TINY.env, vehicle))
    assert got.dtype == torch.float64
    assert got.shape == (3, 4)
    # Later calls keep the first call's positions as the hover reference.
    x2 = x.copy()
    x2[:, 2] -= 0.5
    got2 = ctrl(0.02, torch.from_numpy(x2))
    action2, _ = model.predict(observe(x2, x[:, 0:3], TINY.env), deterministic=True)
    np.testing.assert_array_equal(got2.numpy(), action_to_wrench(action2, TINY.env, vehicle))
    assert not np.array_equal(got2.numpy(), got.numpy())
    # It flies under the simulator's closed loop like any controller.
    flight = FlightSpec(Scenario(name="s", duration_s=0.2, initial_euler_deg=(20, 20, 20)), 0)
    res = fly([flight], ctrl, vehicle)
    assert res.control.shape == (1, 10, 4)
    assert np.isfinite(res.control).all()


def test_time_to_final_by_hand() -> None:
    assert time_to_final([0, 10, 50, 96, 100, 100], window=1, frac=0.05) == (3, 100.0)
    assert time_to_final([0, 10, 50, 96, 100, 100], window=2, frac=0.05) == (4, 100.0)
    idx, final = time_to_final([-100, -50, -20, -21], window=1, frac=0.05)
    assert (idx, final) == (2, -21.0)  # within 5 % of |final| below a negative final


def test_random_policy_seeded_and_config_strict() -> None:
    obs = np.zeros((5, 15), np.float32)
    np.testing.assert_array_equal(random_policy(1)(obs), random_policy(1)(obs))
    assert np.abs(random_policy(1)(obs)).max() <= 1.0
    with pytest.raises(ValidationError, match="extra"):
        PPOTrainConfig(total_steps=10)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        PPOTrainConfig.model_validate({"env": {"max_wind_m_s": -1.0}})


def test_training_leaves_no_sb3_log_folder_in_the_temporary_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    result = train_ppo(TINY, tmp_path / "model", progress=False)
    assert result.env_steps >= TINY.total_timesteps
    assert [p.name for p in scratch.iterdir() if p.name.startswith("SB3-")] == []
