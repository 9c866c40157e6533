"""Gymnasium environments around Mason's Rust tasks.

`MasonEnv` is a plain Box-observation environment; `MasonGoalEnv` the goal-conditioned Dict
variant (observation / achieved_goal / desired_goal, a vectorised `compute_reward`) that SB3's
`HerReplayBuffer` needs; `MasonVectorEnv` a native `gymnasium.vector.VectorEnv` stepping N Rust
environments on threads.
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
        layout = self._core.goal_layout
        if layout is None:
            raise ValueError(f"task {task!r} is not goal-conditioned")
        (a0, a1), (d0, d1) = layout
        self._achieved, self._desired = slice(a0, a1), slice(d0, d1)
        self.goal_info_keys = tuple(self._core.goal_info_keys)
        self._goal_dim = a1 - a0
        box = self.observation_space
        keep = np.r_[0:d0, d1 : box.shape[0]]
        self._keep = keep
        k = len(self.goal_info_keys)
        extra_low = np.tile(np.array([0.0, -np.inf], dtype=np.float32), k)
        extra_high = np.tile(np.array([1.0, np.inf], dtype=np.float32), k)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(box.low[keep], box.high[keep], dtype=np.float32),
                "achieved_goal": spaces.Box(
                    np.r_[box.low[a0:a1], extra_low], np.r_[box.high[a0:a1], extra_high], dtype=np.float32
                ),
                "desired_goal": spaces.Box(
                    np.r_[box.low[d0:d1], extra_low], np.r_[box.high[d0:d1], extra_high], dtype=np.float32
                ),
            }
        )

    def _carried(self, info: dict) -> np.ndarray:
        """The reward's info figures as (presence, value) pairs."""
        pairs = [(1.0, info[key]) if key in info else (0.0, 0.0) for key in self.goal_info_keys]
        return np.asarray(pairs, dtype=np.float32).reshape(-1)

    def _split(self, obs: np.ndarray, info: dict) -> dict[str, np.ndarray]:
        carried = self._carried(info)
        return {
            "observation": obs[self._keep],
            "achieved_goal": np.r_[obs[self._achieved], carried].astype(np.float32),
            "desired_goal": np.r_[obs[self._desired], np.zeros_like(carried)].astype(np.float32),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        return self._split(obs, {}), info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        return self._split(obs, info), reward, terminated, truncated, info

    def _info_of(self, achieved: np.ndarray, info: dict) -> dict:
        """`info` where it holds every figure the reward reads, else the figures the achieved goal
        carries."""
        if all(key in info for key in self.goal_info_keys):
            return info
        carried = achieved[self._goal_dim :]
        return {
            key: float(carried[2 * j + 1]) for j, key in enumerate(self.goal_info_keys) if carried[2 * j] > 0.5
        }

    def compute_reward(self, achieved_goal, desired_goal, info):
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
        g = self._goal_dim
        infos = [self._info_of(a, i) for a, i in zip(achieved, infos)]
        rewards = self._core.goal_rewards(
            np.ascontiguousarray(achieved[:, :g]), np.ascontiguousarray(desired[:, :g]), infos
        )
        return float(rewards[0]) if one else rewards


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

    def step(self, actions):
        obs, rewards, terminated, truncated, final_obs, raw = self._core.step(
            _action(actions, self._action_shape)
        )
        ended = terminated | truncated
        infos = _vector_info(raw)
        if ended.any():
            infos["final_obs"] = np.array(
                [final_obs[i] if e else None for i, e in enumerate(ended)], dtype=object
            )
            infos["_final_obs"] = ended
            infos["final_info"] = _vector_info(raw["final_info"])
            infos["_final_info"] = ended
        return obs, rewards, terminated, truncated, infos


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
