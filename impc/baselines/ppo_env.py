r"""Reinforcement-learning environments over the project's simulator (the PPO baseline).

The environment *is* :class:`impc.sim.simulator.Simulator`: same vehicle, IMU model,
actuator limits (the mixer saturates), 50 Hz control and wind. Two front ends:

- :class:`HoverVecEnv`, a stable-baselines3 ``VecEnv`` that steps ``n_envs`` flights as one
  batched simulator. All sub-environments share fixed-length episodes (``episode_s``); a
  flight that loses control (tilt > 60° or ground) gets ``−lost_penalty`` once and then sits
  in an absorbing state (observation :data:`ABSORBING_OBS`, reward 0) until the batch resets.
- :class:`HoverEnv`, a single-flight ``gymnasium.Env`` (``terminated`` at loss of control,
  ``truncated`` at the end of the episode) that passes ``gymnasium``'s and SB3's ``check_env``.

**Observation** (15 values, float32, clipped to ±``obs_clip``): the classic integrator's
estimate x^I and the reference (hover: level, yaw 0, at the start position ``r_0``),

.. math:: o = \big[(r - r_0)/s_r,\ \Theta/s_\Theta,\ v/s_v,\ \omega/s_\omega,\
          \Theta_d/s_\Theta\big].

**Action** ``a ∈ [−1, 1]⁴`` (clipped), mapped around hover:
``T = m g (1 + a₀ · thrust_frac)``, ``τ_i = a_{i+1} · torque_max_nm[i]``; the simulator's
mixer then clips every rotor to its thrust limits.

**Reward** per control step (truth, not the estimate), with the Euler error
``e = wrap(Θ − Θ_d)`` (rad), body rates ω (rad/s) and velocity v (m/s):

.. math:: c = \sum_i w_{att} e_i^2 + w_{rate}\lVert\omega\rVert^2 + w_{vel}\lVert v\rVert^2
          + w_{act}\lVert a\rVert^2, \qquad r = \exp(-c) \in (0, 1],

``−lost_penalty`` at the step that loses control, 0 afterwards. The reward is positive while
flying, so losing control never pays (a plain ``−c`` would reward crashing early).

**Episodes** (training only): initial roll, pitch and yaw each uniform in
±``max_initial_deg``; wind kind uniform over ``wind_kinds`` (none/impulse/step) with speed
uniform in [0, ``max_wind_m_s``], onset uniform in ``wind_start_s``, random direction.
Episode ``i`` of a run seeded ``s`` is :func:`episode_flight` ``(config, s, i)``.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from stable_baselines3.common.vec_env import VecEnv

from impc.arrays import F32, F64
from impc.baselines.config import PPOEnvConfig
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import Simulator
from impc.sim.wind import WindDirection, WindKind

OBS_SIZE = 15
ACT_SIZE = 4


def absorbing_obs(config: PPOEnvConfig) -> F32:
    """The observation (15,) of a flight after it lost control: every channel at +obs_clip.

    Never seen in flight: the reference channels ``Θ_d/s_Θ`` stay within π/s_Θ < obs_clip.
    """
    return np.full(OBS_SIZE, config.obs_clip, dtype=np.float32)


ABSORBING_OBS = absorbing_obs(PPOEnvConfig())
"""The absorbing observation of the default configuration."""


def episode_flight(config: PPOEnvConfig, seed: int, index: int) -> FlightSpec:
    """Training episode ``index`` of a run seeded ``seed``: random attitude and wind.

    Args:
        config: the episode distribution.
        seed: the training seed.
        index: the episode index (0, 1, ...).

    Returns:
        The flight (scenario + simulator seed), a function of ``(seed, index)`` only.
    """
    flight_seed, draw_seed = np.random.SeedSequence([seed, index]).generate_state(2)
    rng = np.random.default_rng(int(draw_seed))
    euler = rng.uniform(-config.max_initial_deg, config.max_initial_deg, 3)
    kind = config.wind_kinds[int(rng.integers(len(config.wind_kinds)))]
    speed = float(rng.uniform(0.0, config.max_wind_m_s))
    lo, hi = config.wind_start_s
    start = float(rng.uniform(lo, hi))
    direction = (WindDirection.AGAINST_HEADING, WindDirection.ALONG_HEADING)[int(rng.integers(2))]
    if kind is WindKind.NONE:
        wind = WindSpec()
    else:
        length = config.impulse_duration_s if kind is WindKind.IMPULSE else config.step_duration_s
        wind = WindSpec(
            kind=kind, speed_m_s=speed, start_s=start, duration_s=length, direction=direction
        )
    scenario = Scenario(
        name=f"ppo_train_{index:07d}",
        duration_s=config.episode_s,
        initial_euler_deg=(float(euler[0]), float(euler[1]), float(euler[2])),
        initial_position_m=config.initial_position_m,
        wind=wind,
    )
    return FlightSpec(scenario=scenario, seed=int(flight_seed))


def action_to_wrench(action: npt.ArrayLike, config: PPOEnvConfig, vehicle: VehicleParams) -> F64:
    """Normalised actions (B, 4) in [−1, 1] (clipped) -> wrench commands ``[T, τ]`` (B, 4)."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1, ACT_SIZE), -1.0, 1.0)
    w = np.empty_like(a)
    w[:, 0] = vehicle.hover_thrust_n * (1.0 + config.thrust_frac * a[:, 0])
    w[:, 1:] = a[:, 1:] * np.asarray(config.torque_max_nm)
    return w


def observe(x_est: F64, r0: F64, config: PPOEnvConfig) -> F32:
    """Policy observation (B, 15) from estimates x^I (B, 12) and start positions r0 (B, 3)."""
    c = config
    o = np.zeros((x_est.shape[0], OBS_SIZE))
    o[:, 0:3] = (x_est[:, 0:3] - r0) / c.pos_scale_m
    o[:, 3:6] = x_est[:, 3:6] / c.angle_scale_rad
    o[:, 6:9] = x_est[:, 6:9] / c.vel_scale_m_s
    o[:, 9:12] = x_est[:, 9:12] / c.rate_scale_rad_s
    o[:, 12:15] = 0.0  # Θ_d = hover (level, yaw 0) / s_Θ
    return np.clip(o, -c.obs_clip, c.obs_clip).astype(np.float32)


def _euler_321(q: F64) -> F64:
    """3-2-1 Euler angles (B, 3) of unit quaternions (B, 4) (w, x, y, z)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack((roll, pitch, yaw), -1)


def step_cost(state: F64, action: F64, config: PPOEnvConfig) -> F64:
    """Cost c (B,) of true states (B, 13) ``[r, v, q, ω]`` under normalised actions (B, 4)."""
    e = _euler_321(state[:, 6:10])
    e = (e + np.pi) % (2 * np.pi) - np.pi
    c = config
    cost: F64 = (
        c.w_att * (e**2).sum(-1)
        + c.w_rate * (state[:, 10:13] ** 2).sum(-1)
        + c.w_vel * (state[:, 3:6] ** 2).sum(-1)
        + c.w_act * (np.clip(action, -1.0, 1.0) ** 2).sum(-1)
    )
    return cost


def spaces(config: PPOEnvConfig) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """Observation box (±``obs_clip``, 15) and action box ([−1, 1], 4), float32."""
    lim = np.float32(config.obs_clip)
    obs = gym.spaces.Box(-lim, lim, (OBS_SIZE,), np.float32)
    act = gym.spaces.Box(-1.0, 1.0, (ACT_SIZE,), np.float32)
    return obs, act


class HoverVecEnv(VecEnv):
    """``n_envs`` training flights stepped as one batched :class:`Simulator` (SB3 ``VecEnv``).

    Episodes of a batch start and end together after ``episode_s``; then every sub-env
    reports ``done`` with ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]``
    (True where the flight kept control, so PPO bootstraps) and ``info["episode"]`` (return
    ``r``, length ``l``, wall time ``t``, plus ``lost`` and the final true tilt ``tilt_deg``),
    and the next batch (episode indices ``n_envs`` further on) begins.

    Args:
        config: episode distribution, observation, action and reward.
        n_envs: flights per batch.
        seed: training seed (``seed()`` replaces it and restarts the episode count).
        vehicle: the true vehicle (default Iris).
        sim_config: simulator settings.
    """

    def __init__(
        self,
        config: PPOEnvConfig,
        n_envs: int,
        seed: int = 0,
        vehicle: VehicleParams | None = None,
        sim_config: SimConfig | None = None,
    ) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.config, self.vehicle = config, vehicle or VehicleParams()
        self.sim_config = sim_config or SimConfig()
        self.render_mode: str | None = None
        self.train_seed, self.next_episode = seed, 0
        obs_space, act_space = spaces(config)
        super().__init__(n_envs, obs_space, act_space)
        self._absorbing = absorbing_obs(config)
        self._actions = np.zeros((n_envs, ACT_SIZE))
        self.sim: Simulator | None = None
        self._t0 = time.perf_counter()

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Use ``seed`` as the training seed from the next reset on (episode count restarts)."""
        if seed is not None:
            self.train_seed, self.next_episode = int(seed), 0
        return [seed] * self.num_envs

    def reset(self) -> F32:
        """Start the next batch of episodes; return observations (n_envs, 15)."""
        n = self.num_envs
        k0 = self.next_episode
        flights = [episode_flight(self.config, self.train_seed, k0 + i) for i in range(n)]
        self.flights = flights
        self.next_episode += n
        self.sim = Simulator(flights, self.vehicle, self.sim_config)
        x = self.sim.estimate()
        self._r0 = x[:, 0:3].copy()
        self._obs = observe(x, self._r0, self.config)
        self._returns = np.zeros(n)
        self.reset_infos = [{} for _ in range(n)]
        return self._obs.copy()

    def step(
        self, actions: npt.NDArray[Any]
    ) -> tuple[F32, F32, npt.NDArray[np.bool_], list[dict[str, Any]]]:
        """Step every flight one control period with actions (n_envs, 4)."""
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions: npt.NDArray[Any]) -> None:
        """Store actions (n_envs, 4) for :meth:`step_wait`."""
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, ACT_SIZE)

    def step_wait(self) -> tuple[F32, F32, npt.NDArray[np.bool_], list[dict[str, Any]]]:
        """One control period for every flight: (obs, reward, done, infos)."""
        if self.sim is None:
            raise RuntimeError("step_wait: call reset() first")
        sim, n = self.sim, self.num_envs
        was_alive = sim.alive.copy()
        sim.step(action_to_wrench(self._actions, self.config, self.vehicle))
        reward = np.exp(-step_cost(sim.state, self._actions, self.config))
        newly_lost = was_alive & ~sim.alive
        reward[newly_lost] = -self.config.lost_penalty
        reward[~was_alive] = 0.0
        self._returns += reward
        obs = observe(sim.estimate(), self._r0, self.config)
        obs[~sim.alive] = self._absorbing
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        done = np.full(n, sim.done)
        if sim.done:
            q = sim.state[:, 6:10]
            tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
            wall = round(time.perf_counter() - self._t0, 6)
            for i in range(n):
                infos[i]["terminal_observation"] = obs[i]
                infos[i]["TimeLimit.truncated"] = bool(sim.alive[i])
                infos[i]["episode"] = {
                    "r": float(self._returns[i]),
                    "l": sim.n_ctrl,
                    "t": wall,
                    "lost": bool(not sim.alive[i]),
                    "tilt_deg": float(tilt[i]),
                }
            obs = self.reset()
        self._obs = obs
        return obs.copy(), reward.astype(np.float32), done, infos

    def close(self) -> None:
        """Drop the simulator."""
        self.sim = None

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The env-level attribute, once per requested sub-env (they share one object)."""
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an env-level attribute (shared by every sub-env)."""
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call an env-level method once per requested sub-env."""
        fn = getattr(self, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]], indices: Any = None
    ) -> list[bool]:
        """No sub-env is a gymnasium wrapper."""
        return [False for _ in self._indices(indices)]


class HoverEnv(gym.Env[npt.NDArray[Any], npt.NDArray[Any]]):
    """One training flight as a ``gymnasium.Env`` (the same maps as :class:`HoverVecEnv`).

    ``reset(seed=s)`` restarts the episode count of training seed ``s``; a plain ``reset()``
    flies the next episode. ``terminated`` at loss of control (reward ``−lost_penalty``),
    ``truncated`` after ``episode_s``.

    Args:
        config: episode distribution, observation, action and reward.
        seed: training seed until ``reset(seed=...)`` sets another.
        vehicle: the true vehicle (default Iris).
        sim_config: simulator settings.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's API)

    def __init__(
        self,
        config: PPOEnvConfig | None = None,
        seed: int = 0,
        vehicle: VehicleParams | None = None,
        sim_config: SimConfig | None = None,
    ) -> None:
        self.config = config or PPOEnvConfig()
        self.vehicle = vehicle or VehicleParams()
        self.sim_config = sim_config or SimConfig()
        self.observation_space, self.action_space = spaces(self.config)
        self.train_seed, self.next_episode = seed, 0
        self.sim: Simulator | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[F32, dict[str, Any]]:
        """Start the next episode (or episode 0 of ``seed``); return (obs (15,), info)."""
        super().reset(seed=seed)
        if seed is not None:
            self.train_seed, self.next_episode = seed, 0
        self.flight = episode_flight(self.config, self.train_seed, self.next_episode)
        self.next_episode += 1
        self.sim = Simulator([self.flight], self.vehicle, self.sim_config)
        x = self.sim.estimate()
        self._r0 = x[:, 0:3].copy()
        return observe(x, self._r0, self.config)[0], {"flight_seed": self.flight.seed}

    def step(self, action: npt.NDArray[Any]) -> tuple[F32, float, bool, bool, dict[str, Any]]:
        """One control period: (obs (15,), reward, terminated, truncated, info)."""
        if self.sim is None or self.sim.done or not self.sim.alive[0]:
            raise RuntimeError("step: the episode is over, call reset()")
        sim = self.sim
        a = np.asarray(action, dtype=np.float64).reshape(1, ACT_SIZE)
        applied = sim.step(action_to_wrench(a, self.config, self.vehicle))
        lost = not bool(sim.alive[0])
        if lost:
            reward = -self.config.lost_penalty
            obs = absorbing_obs(self.config)
        else:
            reward = float(np.exp(-step_cost(sim.state, a, self.config))[0])
            obs = observe(sim.estimate(), self._r0, self.config)[0]
        return obs, reward, lost, sim.done and not lost, {"wrench": applied[0].copy()}


__all__ = [
    "ABSORBING_OBS",
    "ACT_SIZE",
    "OBS_SIZE",
    "HoverEnv",
    "HoverVecEnv",
    "PPOEnvConfig",
    "absorbing_obs",
    "action_to_wrench",
    "episode_flight",
    "observe",
    "spaces",
    "step_cost",
]
