"""Gymnasium environments around Mason's Rust tasks.

`MasonEnv` is a plain Box-observation environment; `MasonGoalEnv` the goal-conditioned Dict
variant (observation / achieved_goal / desired_goal, a vectorised `compute_reward`) that SB3's
`HerReplayBuffer` needs; `MasonVectorEnv` a native `gymnasium.vector.VectorEnv` stepping N Rust
environments on threads, and `MasonGoalVectorEnv` its goal twin.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core

#: Episode seeds drawn when `reset` is given none: the 10,000 training structures (design §3).
TRAIN_SEEDS = range(10_000)
#: The 100 evaluation structures, disjoint from the training ones.
EVAL_SEEDS = range(2**32, 2**32 + 100)


def _config_text(config: str | os.PathLike | None) -> str | None:
    """Task settings: a TOML file's path, or None for the task's defaults."""
    if config is None:
        return None
    with open(config, encoding="utf-8") as f:
        return f.read()


def _action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(action, dtype=np.float32)
    if a.shape != shape:
        raise ValueError(f"action of shape {a.shape}: expected {shape}")
    return np.ascontiguousarray(a)


class MasonEnv(gym.Env):
    """One Mason task as a Gymnasium environment.

    `task` is a name from `mason.tasks()` (`path-finding`, `place-gnd`, ...); `config` an optional
    TOML file overriding its settings (as `mason train --config`). Actions are float32 in
    [-1, 1]; the GIL is released while Rust steps.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str,
        config: str | os.PathLike | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self.task = task
        self.render_mode = render_mode
        self._size = (int(width), int(height))
        self._core = _core.Env(task, _config_text(config))
        # Only tasks that draw (the simulator's) advertise `rgb_array`; the toy tasks do not.
        drawable = self._core.render(8, 8) is not None
        self.metadata = {**type(self).metadata, "render_modes": ["rgb_array"] if drawable else []}
        if render_mode is not None and not drawable:
            # Clients that ask every env for frames (SB3's make_vec_env asks for rgb_array) still
            # get the env, told that it will not draw.
            gym.logger.warn(f"task {task!r} does not draw: render_mode {render_mode!r} ignored")
            self.render_mode = None
        low, high = self._core.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        low, high = self._core.action_bounds()
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self._action_shape = self.action_space.shape

    @property
    def max_episode_steps(self) -> int:
        return self._core.max_episode_steps

    def _episode_seed(self, seed: int | None) -> int:
        if seed is not None:
            if seed < 0:
                raise ValueError(f"seed {seed}: expected a non-negative integer")
            return int(seed)
        return int(self.np_random.integers(TRAIN_SEEDS.start, TRAIN_SEEDS.stop))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self._core.reset(self._episode_seed(seed)), {}

    def sensor_images(self) -> dict[str, np.ndarray]:
        """The latest images of the task's own sensors: `tactile_left` and `tactile_right`, each
        `(height, width, 3)` uint8, when the task's settings switch the fingertip DIGITs on
        (`assets/tasks/place_gnd_tactile.toml`); empty otherwise."""
        return self._core.sensor_images()

    def render(self):
        """With `render_mode="rgb_array"`: the scene as a `(height, width, 3)` uint8 array (the
        robot, the parts, the target as a green ghost), drawn by Mason's software rasteriser."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        frame = self._core.render(*self._size)
        if frame is None:
            raise NotImplementedError(f"task {self.task!r} does not draw")
        return frame

    def step(self, action):
        obs, reward, terminated, truncated, info = self._core.step(_action(action, self._action_shape))
        return obs, reward, terminated, truncated, info


class _GoalSplit:
    """How a goal twin splits its task's flat observation into HER's Dict (see `MasonGoalEnv`),
    for one observation or a batch, and the rewards `compute_reward` gives."""

    def __init__(self, core: Any, task: str, box: spaces.Box):
        layout = core.goal_layout
        if layout is None:
            raise ValueError(f"task {task!r} is not goal-conditioned")
        self._core = core
        (a0, a1), (d0, d1) = layout
        self.achieved, self.desired = slice(a0, a1), slice(d0, d1)
        self.info_keys = tuple(core.goal_info_keys)
        self.goal_dim = a1 - a0
        self.keep = np.r_[0:d0, d1 : box.shape[0]]
        k = len(self.info_keys)
        extra_low = np.tile(np.array([0.0, -np.inf], dtype=np.float32), k)
        extra_high = np.tile(np.array([1.0, np.inf], dtype=np.float32), k)
        self.space = spaces.Dict(
            {
                "observation": spaces.Box(box.low[self.keep], box.high[self.keep], dtype=np.float32),
                "achieved_goal": spaces.Box(
                    np.r_[box.low[a0:a1], extra_low], np.r_[box.high[a0:a1], extra_high], dtype=np.float32
                ),
                "desired_goal": spaces.Box(
                    np.r_[box.low[d0:d1], extra_low], np.r_[box.high[d0:d1], extra_high], dtype=np.float32
                ),
            }
        )

    def carried(self, info: dict) -> np.ndarray:
        """The reward's info figures as (presence, value) pairs."""
        pairs = [(1.0, info[key]) if key in info else (0.0, 0.0) for key in self.info_keys]
        return np.asarray(pairs, dtype=np.float32).reshape(-1)

    def split(self, obs: np.ndarray, carried: np.ndarray) -> dict[str, np.ndarray]:
        """`obs` `(..., D)` and `carried` `(..., 2k)` as the Dict."""
        return {
            "observation": obs[..., self.keep],
            "achieved_goal": np.concatenate([obs[..., self.achieved], carried], axis=-1).astype(np.float32),
            "desired_goal": np.concatenate([obs[..., self.desired], np.zeros_like(carried)], axis=-1).astype(
                np.float32
            ),
        }

    def _info_of(self, achieved: np.ndarray, info: dict) -> dict:
        """`info` where it holds every figure the reward reads, else the figures the achieved goal
        carries."""
        if all(key in info for key in self.info_keys):
            return info
        carried = achieved[self.goal_dim :]
        return {key: float(carried[2 * j + 1]) for j, key in enumerate(self.info_keys) if carried[2 * j] > 0.5}

    def rewards(self, achieved_goal, desired_goal, info):
        """Rewards for goals of shape `(g,)` (one info dict, possibly empty; returns a float) or
        `(N, g)` (N info dicts, or one for all; returns an `(N,)` float32 array)."""
        achieved = np.asarray(achieved_goal, dtype=np.float32)
        desired = np.asarray(desired_goal, dtype=np.float32)
        one = achieved.ndim == 1
        if one:
            if not isinstance(info, dict):
                raise ValueError("compute_reward: one goal takes one info dict")
            achieved, desired, info = achieved[None, :], desired[None, :], [info]
        infos = [info] * len(achieved) if isinstance(info, dict) else list(info)
        if achieved.shape != desired.shape or len(infos) != len(achieved):
            raise ValueError(
                f"compute_reward: achieved goals {achieved.shape}, desired goals {desired.shape} and "
                f"{len(infos)} infos: expected the same number of each, goals of one length"
            )
        g = self.goal_dim
        infos = [self._info_of(a, i) for a, i in zip(achieved, infos)]
        rewards = self._core.goal_rewards(
            np.ascontiguousarray(achieved[:, :g]), np.ascontiguousarray(desired[:, :g]), infos
        )
        return float(rewards[0]) if one else rewards


class MasonGoalEnv(MasonEnv):
    """The goal-conditioned variant: Dict observations for hindsight experience replay.

    `achieved_goal` is what the agent moved (the TCP position in path finding, the held part's
    9-D pose in placement) followed by what its reward needs from the step's info (for each of
    `goal_info_keys`, a presence flag and the value: `phi_acc`, and at an episode's last step the
    final cost's figures); `desired_goal` is the target followed by zeros of the same length, and
    `observation` the rest. So `compute_reward` needs no info: given the goals alone (as SB3's
    `HerReplayBuffer` passes them by default, with empty infos), or with the step's info, it gives
    exactly the reward `step` returned; for relabelled desired goals, the reward had they been the
    target (a desired goal's trailing values are ignored).
    """

    def __init__(
        self, task: str, config: str | os.PathLike | None = None, render_mode: str | None = None, **kwargs
    ):
        super().__init__(task, config, render_mode, **kwargs)
        self._goals = _GoalSplit(self._core, task, self.observation_space)
        self.goal_info_keys = self._goals.info_keys
        self.observation_space = self._goals.space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        return self._goals.split(obs, self._goals.carried({})), info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        return self._goals.split(obs, self._goals.carried(info)), reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        """Rewards for goals of shape `(g,)` (one info dict, possibly empty; returns a float) or
        `(N, g)` (N info dicts, or one for all; returns an `(N,)` float32 array)."""
        return self._goals.rewards(achieved_goal, desired_goal, info)


class MasonVectorEnv(VectorEnv):
    """N copies of a task stepped in parallel in Rust, resetting ended episodes in the same step
    (`AutoresetMode.SAME_STEP`: `info["final_obs"]` and `info["final_info"]` hold what ended).

    Environment `i`'s episodes are seeded `seed + k·N + i` from the `seed` given to `reset`, so a
    run is reproducible whatever the thread timing.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        task: str,
        num_envs: int,
        config: str | os.PathLike | None = None,
        threads: int | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ):
        if render_mode is not None:
            raise ValueError(
                f"render_mode {render_mode!r}: the native vector env does not draw; the single envs do "
                "(gym.make(id, render_mode='rgb_array'), or make_vec with vectorization_mode='sync')"
            )
        text = _config_text(config)
        self.task = task
        self.num_envs = int(num_envs)
        self._core = _core.VecEnv(task, self.num_envs, threads, text)
        # make_vec passes the id's T; the task's settings fix the episode length, so a different
        # one is an error rather than a limit silently not applied.
        steps = self._core.max_episode_steps
        if max_episode_steps is not None and max_episode_steps != steps:
            raise ValueError(
                f"max_episode_steps={max_episode_steps}: task {task!r} ends its episodes after {steps} steps "
                "(its `steps` setting); set `steps` in the task's config instead"
            )
        self.single_observation_space = spaces.Box(*self._core.observation_bounds(), dtype=np.float32)
        self.single_action_space = spaces.Box(*self._core.action_bounds(), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._action_shape = self.action_space.shape

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if isinstance(seed, (list, tuple)):
            if list(seed) != list(range(seed[0], seed[0] + self.num_envs)):
                raise ValueError("seeds for a MasonVectorEnv must be consecutive: give one base seed")
            seed = seed[0]
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(TRAIN_SEEDS.start, TRAIN_SEEDS.stop))
        elif seed < 0:
            raise ValueError(f"seed {seed}: expected a non-negative integer")
        return self._core.reset(int(seed)), {}

    @property
    def max_episode_steps(self) -> int:
        return self._core.max_episode_steps

    def step(self, actions):
        obs, rewards, terminated, truncated, final_obs, raw = self._core.step(
            _action(actions, self._action_shape)
        )
        ended = terminated | truncated
        infos = _vector_info(raw)
        if ended.any():
            infos["final_obs"] = np.array(
                [self._final(final_obs[i], raw["final_info"], i) if e else None for i, e in enumerate(ended)],
                dtype=object,
            )
            infos["_final_obs"] = ended
            infos["final_info"] = _vector_info(raw["final_info"])
            infos["_final_info"] = ended
        return self._observe(obs, raw), rewards, terminated, truncated, infos

    def _observe(self, obs: np.ndarray, raw: dict | None) -> Any:
        return obs

    def _final(self, obs: np.ndarray, raw: dict, i: int) -> Any:
        return obs


class MasonGoalVectorEnv(MasonVectorEnv):
    """The goal twins' native vector env: `MasonVectorEnv` with `MasonGoalEnv`'s Dict observations
    (each env's step info carried in its achieved goal) and its `compute_reward`."""

    def __init__(self, task: str, num_envs: int, config: str | os.PathLike | None = None, **kwargs):
        super().__init__(task, num_envs, config, **kwargs)
        # One env of the task gives the goal layout and computes the rewards.
        self._goals = _GoalSplit(_core.Env(task, _config_text(config)), task, self.single_observation_space)
        self.goal_info_keys = self._goals.info_keys
        self.single_observation_space = self._goals.space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        return self._observe(obs, None), info

    def _carried(self, raw: dict | None, rows: slice | int) -> np.ndarray:
        """(presence, value) of each reward figure, for the envs in `rows`."""
        n = len(range(self.num_envs)[rows]) if isinstance(rows, slice) else 1
        pairs = np.zeros((n, len(self.goal_info_keys), 2), dtype=np.float32)
        for j, key in enumerate(self.goal_info_keys):
            if raw is not None and key in raw:
                values, present = raw[key]
                pairs[:, j, 0] = np.asarray(present)[rows]
                pairs[:, j, 1] = np.where(np.asarray(present)[rows], np.asarray(values)[rows], 0.0)
        return pairs.reshape(n, -1)

    def _observe(self, obs: np.ndarray, raw: dict | None) -> Any:
        return self._goals.split(obs, self._carried(raw, slice(None)))

    def _final(self, obs: np.ndarray, raw: dict, i: int) -> Any:
        return self._goals.split(obs, self._carried(raw, i)[0])

    def compute_reward(self, achieved_goal, desired_goal, info):
        """As `MasonGoalEnv.compute_reward`."""
        return self._goals.rewards(achieved_goal, desired_goal, info)


def _vector_info(raw: dict) -> dict:
    """`{key: (values, present)}` as Gymnasium's vector info: `{key: values, "_key": present}`."""
    infos = {}
    for key, value in raw.items():
        if key == "final_info":
            continue
        values, present = value
        infos[key] = values
        infos["_" + key] = present
    return infos
