"""A shipped policy loaded from Python acts alone, as `mason eval` measured it."""

import json
from pathlib import Path

import gymnasium as gym
import mason
import numpy as np
import pytest

POLICIES = Path(__file__).resolve().parents[2] / "assets" / "policies"


def test_the_shipped_place_gnd_policy_places_an_unseen_structure_as_its_evaluation_records():
    policy = mason.Policy.load(POLICIES / "place-gnd")
    recorded = json.loads((POLICIES / "place-gnd" / "eval.json").read_text())["per_episode"][0]
    env = gym.make("mason/Place-gnd-v0")
    assert (policy.observation_dim, policy.action_dim) == (env.observation_space.shape[0], env.action_space.shape[0])
    obs, _ = env.reset(seed=recorded["seed"])
    for _ in range(env.spec.max_episode_steps or 100):
        action = policy.act(obs)
        assert action.dtype == np.float32 and np.all(np.abs(action) <= 1.0)
        obs, _reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert info["final_error_m"] < 0.01
    # As `mason eval` recorded it (to the last digit on the recording machine; other CPUs' matrix
    # kernels round differently).
    assert abs(info["final_error_m"] - recorded["final_error_m"]) < 2e-3
    # A batch acts row by row.
    batch = np.stack([obs, obs * 0.5])
    assert np.array_equal(policy.act(batch)[0], policy.act(obs))


def test_bad_policy_paths_and_observations_say_what_is_wrong(tmp_path):
    with pytest.raises(ValueError, match="nothing"):
        mason.Policy.load(tmp_path / "nothing")
    policy = mason.Policy.load(POLICIES / "place-gnd")
    with pytest.raises(ValueError, match=f"takes {policy.observation_dim}"):
        policy.act(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        policy.act(np.full(policy.observation_dim, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match="expected"):
        policy.act(np.zeros((1, 1, policy.observation_dim), dtype=np.float32))
    # Issue 41: a goal env's Dict raised "float() argument must be ... not 'dict'".
    goal_obs, _ = gym.make("mason/Place-gnd-Goal-v0").reset(seed=0)
    with pytest.raises(ValueError, match="Dict observation .* plain env"):
        policy.act(goal_obs)


def test_the_shipped_structure_policy_reads_every_placed_part_as_it_is():
    policy = mason.Policy.load(POLICIES / "place-structure")
    recorded = json.loads((POLICIES / "place-structure" / "eval.json").read_text())["per_episode"]
    env = gym.make("mason/Place-structure-v0")
    assert (policy.observation_dim, policy.action_dim) == (env.observation_space.shape[0], env.action_space.shape[0])
    for episode in recorded[:2]:
        obs, _ = env.reset(seed=episode["seed"])
        for _ in range(env.spec.max_episode_steps or 100):
            obs, _reward, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                break
        assert abs(info["final_error_m"] - episode["final_error_m"]) < 2e-3
