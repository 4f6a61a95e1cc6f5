"""The PPO environments: they are the simulator, seeded, with the documented maps."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pydantic import ValidationError
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from impc.baselines.ppo_env import (
    HoverEnv,
    HoverVecEnv,
    PPOEnvConfig,
    absorbing_obs,
    action_to_wrench,
    episode_flight,
    observe,
    step_cost,
)
from impc.dynamics.vehicle import VehicleParams
from impc.sim.simulator import Simulator
from impc.sim.wind import WindKind

torch.set_num_threads(1)
SHORT = PPOEnvConfig(episode_s=1.0)  # 50 control steps


def test_action_map_by_hand() -> None:
    vehicle = VehicleParams()
    assert vehicle.hover_thrust_n == pytest.approx(1.5 * 9.80665)
    a = np.array([[0, 0, 0, 0], [1, 1, -1, 0.5], [-2, 3, 0, -1]])
    w = action_to_wrench(a, PPOEnvConfig(), vehicle)
    np.testing.assert_allclose(w[0], [14.709975, 0, 0, 0])
    np.testing.assert_allclose(w[1], [1.5 * 14.709975, 1.0, -1.0, 0.15])
    np.testing.assert_allclose(w[2], [0.5 * 14.709975, 1.0, 0.0, -0.3])  # clipped to [-1, 1]


def test_cost_by_hand() -> None:
    # 10° roll about x, ω = (1, 0, 0) rad/s, v = (0, 0, -2) m/s, a = (0.5, 0, 0, 0).
    half = math.radians(10.0) / 2
    state = np.zeros((1, 13))
    state[0, 6:10] = (math.cos(half), math.sin(half), 0.0, 0.0)
    state[0, 10] = 1.0
    state[0, 5] = -2.0
    c = step_cost(state, np.array([[0.5, 0, 0, 0]]), PPOEnvConfig())
    expected = 16.0 * math.radians(10.0) ** 2 + 0.05 * 1.0 + 0.05 * 4.0 + 0.05 * 0.25
    assert c[0] == pytest.approx(expected, rel=1e-12)


def test_episode_draws_seeded_and_in_range() -> None:
    cfg = PPOEnvConfig()
    assert episode_flight(cfg, 3, 5) == episode_flight(cfg, 3, 5)
    assert episode_flight(cfg, 3, 5) != episode_flight(cfg, 3, 6)
    assert episode_flight(cfg, 3, 5).seed != episode_flight(cfg, 4, 5).seed
    flights = [episode_flight(cfg, 0, i) for i in range(300)]
    euler = np.array([f.scenario.initial_euler_deg for f in flights])
    assert np.abs(euler).max() <= 20.0
    assert np.abs(euler).max() > 19.0  # the range is used, per axis
    speeds = np.array([f.scenario.wind.speed_m_s for f in flights])
    assert speeds.max() <= 10.0
    kinds = [f.scenario.wind.kind for f in flights]
    for kind in (WindKind.NONE, WindKind.IMPULSE, WindKind.STEP):
        assert 70 < kinds.count(kind) < 130
    assert len({f.seed for f in flights}) == 300


def test_vec_env_equals_simulator_exactly() -> None:
    vehicle = VehicleParams()
    env = HoverVecEnv(SHORT, n_envs=3, seed=7)
    obs = env.reset()
    flights = [episode_flight(SHORT, 7, i) for i in range(3)]
    assert env.flights == flights
    sim = Simulator(flights, vehicle)
    r0 = sim.estimate()[:, 0:3].copy()
    np.testing.assert_array_equal(obs, observe(sim.estimate(), r0, SHORT))
    rng = np.random.default_rng(0)
    for k in range(sim.n_ctrl):
        a = rng.uniform(-0.3, 0.3, (3, 4))
        obs, reward, done, infos = env.step(a)
        sim.step(action_to_wrench(a, SHORT, vehicle))
        assert env.sim is not None
        if not done[0]:
            np.testing.assert_array_equal(env.sim.state, sim.state)
        got = np.stack([i["terminal_observation"] for i in infos]) if done[0] else obs
        expected_obs = observe(sim.estimate(), r0, SHORT)
        expected_obs[~sim.alive] = absorbing_obs(SHORT)
        np.testing.assert_array_equal(got, expected_obs)
        expected_r = np.exp(-step_cost(sim.state, a, SHORT)).astype(np.float32)
        np.testing.assert_array_equal(reward[sim.alive], expected_r[sim.alive])
        assert done[0] == (k == sim.n_ctrl - 1)
    assert done.all()
    assert sim.done
    result = sim.result()
    assert [i["episode"]["lost"] for i in infos] == list(result.lost)
    # The batch reset: the next episodes are 3, 4, 5.
    assert env.flights == [episode_flight(SHORT, 7, i) for i in (3, 4, 5)]


def test_lost_flight_pays_once_then_absorbs() -> None:
    env = HoverVecEnv(SHORT, n_envs=2, seed=1)
    env.reset()
    action = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])  # flight 1: full roll torque
    rewards, obs_log = [], []
    for _ in range(50):
        obs, reward, done, infos = env.step(action)
        rewards.append(reward)
        obs_log.append(infos[1].get("terminal_observation", obs[1]))
    r = np.array(rewards)
    lost_at = int(np.flatnonzero(r[:, 1] < 0)[0])
    assert 3 <= lost_at <= 20  # 1 N·m on 0.029 kg·m² tilts past 60° within ~0.3 s
    assert r[lost_at, 1] == -10.0
    assert (r[lost_at + 1 :, 1] == 0.0).all()
    assert (r[:lost_at, 1] > 0).all()
    assert (r[:lost_at, 1] <= 1).all()
    np.testing.assert_array_equal(obs_log[lost_at + 1], absorbing_obs(SHORT))
    assert infos[1]["episode"]["lost"]
    assert not infos[1]["TimeLimit.truncated"]
    assert infos[1]["episode"]["r"] == pytest.approx(float(r[:, 1].sum()), rel=1e-6)
    assert done.all()


def test_single_env_equals_vec_env() -> None:
    single = HoverEnv(SHORT, seed=11)
    vec = HoverVecEnv(SHORT, n_envs=1, seed=11)
    o1, _ = single.reset()
    o2 = vec.reset()
    np.testing.assert_array_equal(o1, o2[0])
    rng = np.random.default_rng(2)
    for _ in range(49):
        a = rng.uniform(-0.2, 0.2, 4).astype(np.float32)
        o1, r1, term, trunc, _ = single.step(a)
        o2, r2, done, _ = vec.step(a[None])
        np.testing.assert_array_equal(o1, o2[0])
        assert r1 == pytest.approx(float(r2[0]), rel=1e-6)
        assert not term
        assert not trunc
        assert not done[0]
    _, _, term, trunc, _ = single.step(np.zeros(4, np.float32))
    assert trunc
    assert not term
    o1, _ = single.reset()  # the next episode: index 1
    assert single.flight == episode_flight(SHORT, 11, 1)


def test_check_env_gymnasium_and_sb3() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "no spec": not made by gymnasium.make
        check_env(HoverEnv(SHORT))
    sb3_check_env(HoverEnv(SHORT), warn=True)


def test_config_rejects_unknown_and_inconsistent() -> None:
    with pytest.raises(ValidationError, match="extra"):
        PPOEnvConfig(max_wind=3.0)  # type: ignore[call-arg]
    with pytest.raises(ValidationError, match="wind_start_s"):
        PPOEnvConfig(wind_start_s=(2.0, 1.0))
    with pytest.raises(ValidationError, match="obs_clip"):
        PPOEnvConfig(obs_clip=5.0)  # π / 0.5 = 6.28
