"""Mason for Python: robotic-construction tasks as Gymnasium environments, the construction-plan
model and the "will it stand?" stability check, all running in Mason's Rust core.

    import gymnasium as gym
    import mason  # registers the ids below

    env = gym.make("mason/Place-gnd-v0")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    report = mason.settle({"blocks": [{"size_m": [0.3, 0.2, 0.1], "position_m": [0, 0, 0.05]}]})
    assert report["stable"]
    assert mason.build("assets/plans/default_wall.toml")["success"]  # can the UR10 build it?

Ids: `mason/PathFinding-v0`, `mason/Place-gnd-v0`, `mason/Place-air-v0`, `mason/Place-wall-v0`,
each with a goal-conditioned Dict twin for HER (`mason/PathFindingGoal-v0`, `mason/Place-gnd-Goal-v0`,
...), and the physics-free toys `mason/PointMass-v0`, `mason/PointMassGoal-v0`, `mason/Pendulum-v0`.
Each id's spec carries its task's T (`max_episode_steps`).
`gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")` gives the native vector env.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from . import _core
from .envs import EVAL_SEEDS, TRAIN_SEEDS, MasonEnv, MasonGoalEnv, MasonGoalVectorEnv, MasonVectorEnv

__all__ = [
    "ENV_IDS",
    "Policy",
    "EVAL_SEEDS",
    "TRAIN_SEEDS",
    "MasonEnv",
    "MasonGoalEnv",
    "MasonGoalVectorEnv",
    "MasonVectorEnv",
    "build",
    "load_plan",
    "order",
    "parse_plan",
    "sequence",
    "settle",
    "tasks",
]

#: Gymnasium id → Mason task.
ENV_IDS = {
    "mason/PathFinding-v0": "path-finding",
    "mason/Place-gnd-v0": "place-gnd",
    "mason/Place-air-v0": "place-air",
    "mason/Place-wall-v0": "place-wall",
    "mason/Place-structure-v0": "place-structure",
    "mason/PointMass-v0": "point-mass",
    "mason/Pendulum-v0": "pendulum",
}


def _goal_id(env_id: str) -> str:
    name = env_id[: -len("-v0")]
    return f"{name}{'-' if '-' in name.split('/')[1] else ''}Goal-v0"


def _register() -> None:
    steps = {name: t for name, _, _, t in _core.tasks()}
    for env_id, task in ENV_IDS.items():
        # Pendulum has no goal to condition on.
        for goal in (False, True) if task != "pendulum" else (False,):
            gym.register(
                id=_goal_id(env_id) if goal else env_id,
                entry_point="mason.envs:MasonGoalEnv" if goal else "mason.envs:MasonEnv",
                vector_entry_point="mason.envs:MasonGoalVectorEnv" if goal else "mason.envs:MasonVectorEnv",
                # The task's T at its default settings: a config that changes `steps` needs
                # `gym.make(id, config=..., max_episode_steps=T)` too.
                max_episode_steps=steps[task],
                kwargs={"task": task},
            )


_register()


class Policy:
    """A trained policy (`mason train`'s actor with its observation statistics), acting alone:

        policy = mason.Policy.load("assets/policies/place-gnd")
        env = gym.make("mason/Place-gnd-v0")
        obs, _ = env.reset(seed=2**32)
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
    """

    def __init__(self, core: Any) -> None:
        self._core = core

    @classmethod
    def load(cls, path: str | os.PathLike) -> Policy:
        """A shipped policy's folder (`assets/policies/<task>`), a run folder or a policy file."""
        return cls(_core.Policy.load(str(path)))

    @property
    def observation_dim(self) -> int:
        return self._core.dims[0]

    @property
    def action_dim(self) -> int:
        return self._core.dims[1]

    def act(self, observation: Any) -> np.ndarray:
        """The deterministic action (float32 in [-1, 1]) for one observation, or actions for a
        `[n, observation_dim]` batch: the plain env's flat observation (`mason/Place-gnd-v0`), not
        the Dict of its goal twin."""
        if isinstance(observation, dict):
            raise ValueError(
                "a Dict observation (a goal env's): the policy acts on the flat observation of the "
                "plain env, e.g. mason/Place-gnd-v0 rather than mason/Place-gnd-Goal-v0"
            )
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim == 1:
            return self._core.act_batch(np.ascontiguousarray(obs[None, :]))[0]
        if obs.ndim == 2:
            return self._core.act_batch(np.ascontiguousarray(obs))
        raise ValueError(f"observation of shape {obs.shape}: expected [obs_dim] or [n, obs_dim]")


def tasks() -> list[dict[str, Any]]:
    """Mason's registered tasks: name, description, whether they run the physics engine, and the
    episode length T at the default settings (`max_episode_steps`)."""
    return [{"name": n, "description": d, "physics": p, "max_episode_steps": t} for n, d, p, t in _core.tasks()]


def parse_plan(text: str, format: str = "json", origin: str = "<python>") -> dict:
    """Parses and checks a construction plan (Mason JSON or TOML, or COMPAS JSON boxes) against
    the default part library; returns it as a dict. Bad plans raise ValueError naming the
    step and field."""
    return json.loads(_core.parse_plan(text, format, origin))


def load_plan(path: str | os.PathLike) -> dict:
    """Reads and checks a plan file (`.toml` or `.json`)."""
    path = Path(path)
    fmt = "toml" if path.suffix.lower() == ".toml" else "json"
    return parse_plan(path.read_text(encoding="utf-8"), fmt, str(path))


def _structure_text(structure: Any) -> tuple[str, str]:
    """A structure as JSON text and where it came from. Takes a path (`.json`, or `.toml` for a
    plan), JSON text, a dict or list (a plan, blocks, COMPAS data), or COMPAS objects (anything
    with `to_jsonstring`, or a list of them)."""
    if isinstance(structure, (os.PathLike, Path)) or (
        isinstance(structure, str) and not structure.lstrip().startswith(("{", "["))
    ):
        path = Path(structure)
        if path.suffix.lower() == ".toml":
            return json.dumps(load_plan(path)), str(path)
        return path.read_text(encoding="utf-8"), str(path)
    if isinstance(structure, str):
        return structure, "<python>"
    if hasattr(structure, "to_jsonstring"):
        return structure.to_jsonstring(), "<compas>"
    if isinstance(structure, (list, tuple)) and structure and hasattr(structure[0], "to_jsonstring"):
        return json.dumps([json.loads(o.to_jsonstring()) for o in structure]), "<compas>"
    return json.dumps(structure), "<python>"


#: The stability check's defaults (simulated seconds, the largest displacement and rotation a
#: standing part may show), Mason's own: the CLI and the Grasshopper components take the same.
_SECONDS, _MAX_DISPLACEMENT_MM, _MAX_ROTATION_DEG = _core.STABILITY_DEFAULTS


def settle(
    structure: Any,
    *,
    seconds: float = _SECONDS,
    max_displacement_mm: float = _MAX_DISPLACEMENT_MM,
    max_rotation_deg: float = _MAX_ROTATION_DEG,
) -> dict:
    """Will it stand? Simulates the structure (no robot) for `seconds` and reports, per part, the
    final pose, displacement and rotation; `stable`; the parts where a failure starts."""
    text, origin = _structure_text(structure)
    return json.loads(_core.stability(text, origin, seconds, max_displacement_mm, max_rotation_deg, False))


def sequence(
    structure: Any,
    *,
    seconds: float = _SECONDS,
    max_displacement_mm: float = _MAX_DISPLACEMENT_MM,
    max_rotation_deg: float = _MAX_ROTATION_DEG,
) -> dict:
    """Can it be built in plan order? Settles each partial structure; reports the first step
    whose structure fails, if any."""
    text, origin = _structure_text(structure)
    return json.loads(_core.stability(text, origin, seconds, max_displacement_mm, max_rotation_deg, True))


def build(structure: Any, *, policy: str | os.PathLike | None = None) -> dict:
    """Can the robot build it, in this order? Builds the structure with the UR10 as `mason build`
    does (the scripted placer, or `policy`: a shipped policy's folder such as
    `assets/policies/place-structure`, or a run) and returns the constructability report: per
    step success, errors, disturbance, the failure's reason and the part's final pose."""
    text, origin = _structure_text(structure)
    return json.loads(_core.build(text, origin, None if policy is None else os.fspath(policy)))


def order(structure: Any, *, robot: bool = True) -> dict:
    """In what order can it be built? Finds an order of the parts (their given order only breaks
    ties) in which every partial structure stands and, with `robot`, the UR10 places every part;
    else names the parts that cannot be placed and why (`found`, `order`, `unplaceable`)."""
    text, origin = _structure_text(structure)
    return json.loads(_core.order(text, origin, robot))
