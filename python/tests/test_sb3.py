"""stable-baselines3 on Mason's environments. SB3 pulls PyTorch (about 5 GB with its CUDA wheels),
so CI runs without it and these tests skip; run them with

    pip install 'stable-baselines3>=2.4' && MASON_LEARN=1 pytest python/tests/test_sb3.py -s  # about 3 minutes
"""

import os
import warnings

import gymnasium as gym
import mason
import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_checker import check_env

ALL_IDS = sorted(mason.ENV_IDS) + [mason._goal_id(i) for i in sorted(mason.ENV_IDS)]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_sb3_check_env_passes(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warns where an env would train badly
        warnings.filterwarnings("ignore", message=".*infinity.*")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
        check_env(gym.make(env_id).unwrapped, warn=True)


def final_distance(model, episodes=10):
    env = gym.make("mason/PathFinding-v0")
    errors = []
    for k in range(episodes):
        obs, _ = env.reset(seed=mason.EVAL_SEEDS[k])
        while True:
            action = model(obs)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                errors.append(info["final_error_m"])
                break
    return float(np.mean(errors))


@pytest.mark.skipif(not os.environ.get("MASON_LEARN"), reason="a learning run (minutes): set MASON_LEARN=1")
def test_sb3_td3_learns_path_finding():
    """A short run with SB3's own TD3 defaults (an update every step, noise 0.1). The seed's settings
    (`examples/sb3_td3.py`: 100 updates every 1,024 steps, noise 0.01) were still worse than standing
    still after 20,480 steps here: too slow and uneven for a test."""
    from stable_baselines3 import TD3
    from stable_baselines3.common.noise import NormalActionNoise

    env = gym.make("mason/PathFinding-v0")
    still = final_distance(lambda obs: np.zeros(6, dtype=np.float32))
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        learning_starts=1000,
        batch_size=256,
        action_noise=NormalActionNoise(np.zeros(6), 0.1 * np.ones(6)),
        policy_kwargs={"net_arch": [400, 300]},
        seed=0,
        device="cpu",
    )
    steps = int(os.environ.get("MASON_LEARN_STEPS", "15000"))
    model.learn(total_timesteps=steps)
    learned = final_distance(lambda obs: model.predict(obs, deterministic=True)[0])
    print(
        f"\nSB3 TD3 on mason/PathFinding-v0 after {steps} steps: mean final error {learned:.3f} m "
        f"on 10 unseen targets (standing still: {still:.3f} m)"
    )
    assert learned < 0.5 * still


GOAL_PHYSICS_IDS = ["mason/PathFindingGoal-v0", "mason/Place-gnd-Goal-v0", "mason/Place-air-Goal-v0", "mason/Place-wall-Goal-v0", "mason/Place-structure-Goal-v0"]


@pytest.mark.parametrize("env_id", GOAL_PHYSICS_IDS)
def test_sb3_td3_with_her_and_its_defaults_trains_on_every_physics_goal_env(env_id):
    """`HerReplayBuffer` as it comes (`copy_info_dict=False`, so `compute_reward` gets empty infos):
    a few hundred steps, gradient steps included, on each physics goal id."""
    from stable_baselines3 import TD3, HerReplayBuffer

    model = TD3("MultiInputPolicy", gym.make(env_id), replay_buffer_class=HerReplayBuffer,
                learning_starts=150, batch_size=32, policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and model._n_updates > 0


def test_sb3_check_env_on_a_goal_id_from_gym_make_takes_the_unwrapped_env():
    """`gym.make` wraps the env (OrderEnforcing, ...), and SB3's checker looks for `compute_reward`
    on the object it is given: pass `.unwrapped`, as docs/python.md's goal-env entry says."""
    env = gym.make("mason/Place-gnd-Goal-v0")
    with pytest.raises(AttributeError, match="compute_reward"):
        check_env(env, warn=False)
    check_env(env.unwrapped, warn=False)
