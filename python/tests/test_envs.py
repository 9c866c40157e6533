"""The Gymnasium environments as a Python user drives them."""

import sys
import threading
import time
import warnings
from pathlib import Path

import gymnasium as gym
import mason
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

PHYSICS_IDS = ["mason/PathFinding-v0", "mason/Place-gnd-v0", "mason/Place-air-v0", "mason/Place-wall-v0", "mason/Place-structure-v0"]
ALL_IDS = sorted(i for i in gym.registry if i.startswith("mason/"))
TOYS = ("PointMass", "Pendulum")


def rollout(env, seed, steps, action_seed=0):
    """Observations, rewards and flags of `steps` steps of seeded random actions."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    record = [obs]
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, _info = env.step(action)
        record.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            break
    return record


def same(a, b):
    flat = lambda x: np.concatenate([np.ravel(v) for v in x.values()]) if isinstance(x, dict) else np.ravel(x)
    if isinstance(a, tuple):
        return all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (dict, np.ndarray)):
        return np.array_equal(flat(a), flat(b))
    return a == b


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env_passes(env_id):
    """Gymnasium's checker, its render check included, on every id: the simulator's tasks with
    `render_mode="rgb_array"`, the toy tasks (which do not draw and do not say they do) without."""
    drawn = not any(toy in env_id for toy in TOYS)
    env = gym.make(env_id, render_mode="rgb_array" if drawn else None)
    assert ("rgb_array" in env.unwrapped.metadata["render_modes"]) == drawn
    with warnings.catch_warnings():
        # Positions and velocities are unbounded: Gymnasium warns about infinite Box bounds.
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped)
    if not drawn:
        # Asked for frames anyway (as SB3's make_vec_env asks every env), it says it will not draw.
        with pytest.warns(UserWarning, match="does not draw"):
            assert gym.make(env_id, render_mode="rgb_array").unwrapped.render_mode is None


@pytest.mark.parametrize("env_id", ["mason/PathFinding-v0", "mason/Place-gnd-v0", "mason/PointMassGoal-v0"])
def test_same_seed_same_trajectory_and_another_seed_differs(env_id):
    a = rollout(gym.make(env_id), seed=5, steps=30)
    b = rollout(gym.make(env_id), seed=5, steps=30)
    assert len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    c = rollout(gym.make(env_id), seed=6, steps=1)
    assert not same(a[0], c[0])


def test_reset_without_a_seed_continues_the_seeded_sequence():
    env = gym.make("mason/PathFinding-v0")
    env.reset(seed=11)
    first, _ = env.reset()
    env.reset(seed=11)
    again, _ = env.reset()
    assert np.array_equal(first, again)


def test_types_as_gymnasium_expects_and_fresh_arrays():
    env = gym.make("mason/Place-gnd-v0")
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape and info == {}
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[-1] = 1.0  # keep holding the part
    obs1, reward, terminated, truncated, info = env.step(action)
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert isinstance(info["distance_m"], float) and isinstance(info["is_success"], bool)
    kept = obs1.copy()
    obs2, *_ = env.step(action)
    assert obs2 is not obs1 and np.array_equal(obs1, kept), "a returned array changed after the next step"
    obs2[:] = np.nan  # scribbling over a returned array must not reach the environment
    obs3, reward3, *_ = env.step(action)
    assert np.isfinite(obs3).all() and np.isfinite(reward3)


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(6, dtype=np.float32), r"shape \(6,\): expected \(7,\)"),
        (np.zeros((1, 7), dtype=np.float32), r"shape \(1, 7\): expected \(7,\)"),
        (
            np.array([0, 0, np.nan, 0, 0, 0, 1], dtype=np.float32),
            "element 2 is NaN: expected a finite number",
        ),
        (np.array([0, 0, 0, np.inf, 0, 0, 1]), "element 3 is inf"),
    ],
)
def test_bad_actions_raise_value_errors_that_say_what_is_wrong(action, message):
    env = gym.make("mason/Place-gnd-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_stepping_outside_an_episode_raises():
    env = mason.MasonEnv("path-finding")
    with pytest.raises(RuntimeError, match="call reset first"):
        env.step(np.zeros(6, dtype=np.float32))
    env.reset(seed=0)
    for _ in range(env.max_episode_steps):
        *_, truncated, _ = env.step(np.zeros(6, dtype=np.float32))
    assert truncated
    with pytest.raises(RuntimeError, match="call reset first"):
        env.step(np.zeros(6, dtype=np.float32))


def test_unknown_tasks_and_bad_settings_are_named(tmp_path):
    with pytest.raises(ValueError, match="unknown task `juggling`"):
        mason.MasonEnv("juggling")
    bad = tmp_path / "pf.toml"
    bad.write_text('steps = "many"\n')
    with pytest.raises(ValueError, match="path-finding"):
        mason.MasonEnv("path-finding", config=bad)
    good = tmp_path / "short.toml"
    good.write_text("steps = 5\n")
    assert mason.MasonEnv("path-finding", config=good).max_episode_steps == 5
    with pytest.raises(ValueError, match="not goal-conditioned"):
        mason.MasonGoalEnv("pendulum")


@pytest.mark.parametrize(
    "env_id",
    ["mason/PathFindingGoal-v0", "mason/Place-gnd-Goal-v0", "mason/Place-air-Goal-v0", "mason/Place-wall-Goal-v0", "mason/Place-structure-Goal-v0"],
)
def test_compute_reward_reproduces_every_step_reward_and_relabels(env_id):
    env = gym.make(env_id).unwrapped
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    achieved, desired, infos, rewards = [], [], [], []
    while True:
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == reward
        # The goals alone carry what the reward needs: SB3's hindsight buffer passes empty infos.
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {}) == reward
        achieved.append(obs["achieved_goal"]), desired.append(obs["desired_goal"])
        infos.append(info), rewards.append(reward)
        if terminated or truncated:
            break
    batch = env.compute_reward(np.array(achieved), np.array(desired), np.array(infos, dtype=object))
    assert batch.shape == (len(rewards),) and np.array_equal(batch, np.float32(rewards))
    # Relabelled with the goal it reached, the last step costs less than with the real target.
    hindsight = env.compute_reward(achieved[-1], achieved[-1], infos[-1])
    assert hindsight > rewards[-1]
    assert np.array_equal(env.compute_reward(np.array(achieved), np.array(desired), [{}] * len(rewards)), batch)
    with pytest.raises(ValueError, match="expected"):
        env.compute_reward(np.zeros((2, 2)), np.zeros((2, 3)), infos[:2])
    # A goal that carries no figures (its flags zero) and no info: the reward cannot be computed.
    with pytest.raises(ValueError, match="info lacks `phi_acc`"):
        env.compute_reward(np.zeros_like(achieved[0]), desired[0], {})


@pytest.mark.parametrize("env_id", ["mason/PointMassGoal-v0", "mason/Place-gnd-Goal-v0", "mason/PathFindingGoal-v0"])
def test_her_with_its_defaults_fills_and_samples_a_replay_buffer(env_id):
    """SB3's HER is the goal env's user, with its defaults (`copy_info_dict=False`: empty infos to
    `compute_reward`); without SB3 its contract is checked above."""
    her = pytest.importorskip("stable_baselines3.her.her_replay_buffer")
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(env_id, n_envs=1, seed=0)
    buffer = her.HerReplayBuffer(1000, venv.observation_space, venv.action_space, env=venv, n_sampled_goal=4)
    obs = venv.reset()
    for _ in range(150):
        action = np.array([venv.action_space.sample()])
        next_obs, reward, done, infos = venv.step(action)
        # As SB3's off-policy algorithms store it: an ended episode's own last observation, not
        # the next episode's first.
        stored = {k: v.copy() for k, v in next_obs.items()}
        if done[0]:
            stored = {k: v[None] for k, v in infos[0]["terminal_observation"].items()}
        buffer.add(obs, stored, action, reward, done, infos)
        obs = next_obs
    sample = buffer.sample(64)
    assert sample.rewards.shape == (64, 1) and np.isfinite(sample.rewards.cpu().numpy()).all()


def test_the_vector_env_equals_single_envs_stepped_in_turn_with_same_step_resets():
    n, steps = 3, 45  # path finding ends at step 40: every env resets once on the way
    venv = gym.make_vec("mason/PathFinding-v0", num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, mason.MasonVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    singles = [mason.MasonEnv("path-finding") for _ in range(n)]
    obs, _ = venv.reset(seed=100)
    for i, env in enumerate(singles):
        first, _ = env.reset(seed=100 + i)
        assert np.array_equal(obs[i], first)
    rng = np.random.default_rng(1)
    episodes = [0] * n
    for t in range(steps):
        actions = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        obs, rewards, terminated, truncated, info = venv.step(actions)
        assert obs.shape == (n, 39) and obs.dtype == np.float32 and rewards.shape == (n,)
        for i, env in enumerate(singles):
            o, r, te, tr, single_info = env.step(actions[i])
            assert rewards[i] == r and terminated[i] == te and truncated[i] == tr
            if te or tr:
                assert info["_final_obs"][i] and np.array_equal(info["final_obs"][i], o)
                assert info["final_info"]["_final_error_m"][i]
                assert info["final_info"]["final_error_m"][i] == single_info["final_error_m"]
                episodes[i] += 1
                o, _ = env.reset(seed=100 + episodes[i] * n + i)
            else:
                assert info["_distance_m"][i] and info["distance_m"][i] == single_info["distance_m"]
            assert np.array_equal(obs[i], o), f"env {i} step {t}"
    assert episodes == [1] * n


def test_every_id_is_registered_with_its_tasks_episode_length():
    assert set(mason.ENV_IDS.values()) == {t["name"] for t in mason.tasks()}
    steps = {t["name"]: t["max_episode_steps"] for t in mason.tasks()}
    for env_id in ALL_IDS:
        task = gym.spec(env_id).kwargs["task"]
        assert gym.spec(env_id).max_episode_steps == steps[task] == mason.MasonEnv(task).max_episode_steps, env_id
    # The wrapper's limit and the task's own end agree: the last step is truncated by both.
    env = gym.make("mason/PointMass-v0")
    env.reset(seed=3)
    for t in range(steps["point-mass"]):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        if terminated:
            break
        assert truncated == (t == steps["point-mass"] - 1)
    with pytest.raises(ValueError, match="ends its episodes after 40 steps"):
        gym.make_vec("mason/PathFinding-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=50)


def test_the_goal_vector_env_equals_goal_envs_stepped_in_turn():
    n, steps = 2, 42  # every path-finding episode ends at step 40
    venv = gym.make_vec("mason/PathFindingGoal-v0", num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, mason.MasonGoalVectorEnv)
    singles = [gym.make("mason/PathFindingGoal-v0").unwrapped for _ in range(n)]
    assert venv.single_observation_space == singles[0].observation_space
    obs, _ = venv.reset(seed=7)
    for i, env in enumerate(singles):
        assert same(env.reset(seed=7 + i)[0], {k: v[i] for k, v in obs.items()})
    rng = np.random.default_rng(2)
    ended = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(actions[i])
            assert rewards[i] == r
            if te or tr:
                final = info["final_obs"][i]
                assert same(final, o), f"env {i} step {t}"
                # The ending step's figures ride in the achieved goal: the reward comes back from it.
                assert venv.unwrapped.compute_reward(final["achieved_goal"], final["desired_goal"], {}) == r
                ended += 1
                o, _ = env.reset(seed=7 + n + i)
            assert same({k: v[i] for k, v in obs.items()}, o), f"env {i} step {t}"
    assert ended == n


def test_vector_env_errors():
    venv = mason.MasonVectorEnv("point-mass", 2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 2\): expected \(2, 2\)"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="element 1 is NaN"):
        venv.step(np.array([[0, 0], [0, np.nan]]))
    with pytest.raises(ValueError, match="consecutive"):
        venv.reset(seed=[0, 5])
    with pytest.raises(ValueError, match="at least 1"):
        mason.MasonVectorEnv("point-mass", 0)
    # Issue 41: it said "Mason's environments do not render", which the single envs disprove.
    with pytest.raises(ValueError, match="native vector env does not draw; the single envs do"):
        mason.MasonVectorEnv("path-finding", 2, render_mode="rgb_array")


def test_other_python_threads_run_while_rust_steps():
    """The GIL is released while Rust steps: a Python thread counts meanwhile. The counting thread
    gives the GIL back after every count and the interpreter's forced switches are rare (1 s), so
    with the GIL held through a step the count could not move during it."""
    env = mason.MasonEnv("place-gnd")
    env.reset(seed=0)
    action = np.zeros(7, dtype=np.float32)
    action[-1] = 1.0
    count, stop = [0], threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1
            time.sleep(0)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1.0)
    thread = threading.Thread(target=spin)
    thread.start()
    try:
        ticks = []
        for _ in range(20):
            before = count[0]
            env.step(action)
            ticks.append(count[0] - before)
    finally:
        stop.set()
        thread.join()
        sys.setswitchinterval(interval)
    assert sum(t > 0 for t in ticks) >= 10, ticks


def test_rgb_array_frames_show_the_scene_and_follow_the_target():
    env = gym.make("mason/Place-gnd-v0", render_mode="rgb_array", width=160, height=120)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped)  # with the render check
    env.reset(seed=0)
    a = env.render()
    assert a.shape == (120, 160, 3) and a.dtype == np.uint8
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 20, "a flat picture"
    env.reset(seed=1)
    assert not np.array_equal(a, env.render()), "another target, the same picture"
    with pytest.raises(ValueError, match="render_mode 'human'"):
        mason.MasonEnv("place-gnd", render_mode="human")


def test_fingertip_sensors_join_the_observation_and_give_images():
    config = Path(__file__).resolve().parents[2] / "assets" / "tasks" / "place_gnd_tactile.toml"
    env = mason.MasonEnv("place-gnd", config=config)
    plain = mason.MasonEnv("place-gnd")
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 96
    obs, _ = env.reset(seed=0)
    touch = obs[65 : 65 + 96]
    assert touch.max() > 0.1, "holding the part presses both gels"
    images = env.sensor_images()
    assert sorted(images) == ["tactile_left", "tactile_right"]
    assert images["tactile_left"].shape == (240, 320, 3) and images["tactile_left"].dtype == np.uint8
    assert plain.sensor_images() == {}
