"""Env steps per second through Python against the same steps run inside Rust, in one process and
one build: the Python overhead per step. Prints JSON (medians of `--runs` runs).

    python python/benches/env_steps.py [--runs 5] [--steps 2000] [--envs 4]

Build the wheel with `maturin build --release` for figures; a dev wheel leaves Mason's own crates
unoptimised.
"""

import argparse
import json
import statistics
import time

import gymnasium as gym
import mason
import numpy as np
from mason import _core

TASKS = {
    "point-mass": "mason/PointMass-v0",
    "path-finding": "mason/PathFinding-v0",
    "place-gnd": "mason/Place-gnd-v0",
}


def per_step(step, reset, steps, seed):
    """Seconds per call of `step`, resetting (seed, seed + 1, ...) as episodes end, like Rust's
    `time_steps`."""
    episode = seed
    reset(episode)
    started = time.perf_counter()
    for _ in range(steps):
        out = step()
        if out[2] or out[3]:
            episode += 1
            reset(episode)
    return (time.perf_counter() - started) / steps


def single(task, env_id, steps, runs):
    rust, core, env, made = [], [], [], []
    raw = _core.Env(task)
    wrapped = mason.MasonEnv(task)
    through_make = gym.make(env_id)
    action = np.zeros(wrapped.action_space.shape, dtype=np.float32)
    if task.startswith("place"):
        action[-1] = 1.0  # keep holding: the episode runs its full length
    for _ in range(runs):
        rust.append(raw.time_steps(steps, action, 0))
        core.append(per_step(lambda: raw.step(action), raw.reset, steps, 0))
        env.append(per_step(lambda: wrapped.step(action), lambda s: wrapped.reset(seed=s), steps, 0))
        made.append(
            per_step(lambda: through_make.step(action), lambda s: through_make.reset(seed=s), steps, 0)
        )
    us = lambda xs: round(statistics.median(xs) * 1e6, 2)
    return {
        "rust_us_per_step": us(rust),
        "core_us_per_step": us(core),
        "env_us_per_step": us(env),
        "gym_make_us_per_step": us(made),
        "overhead_us_env": round(us(env) - us(rust), 2),
        "overhead_us_gym_make": round(us(made) - us(rust), 2),
        "python_steps_per_s": round(1 / statistics.median(env)),
    }


def vector(task, envs, steps, runs):
    core = _core.VecEnv(task, envs)
    venv = mason.MasonVectorEnv(task, envs)
    actions = np.zeros(venv.action_space.shape, dtype=np.float32)
    if task.startswith("place"):
        actions[:, -1] = 1.0
    rust, python = [], []
    for _ in range(runs):
        rust.append(core.time_steps(steps, actions, 0))
        venv.reset(seed=0)
        started = time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        python.append((time.perf_counter() - started) / steps)
    r, p = statistics.median(rust), statistics.median(python)
    return {
        "envs": envs,
        "rust_us_per_vector_step": round(r * 1e6, 2),
        "python_us_per_vector_step": round(p * 1e6, 2),
        "overhead_us": round((p - r) * 1e6, 2),
        "python_env_steps_per_s": round(envs / p),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--envs", type=int, default=4)
    args = parser.parse_args()
    report = {"runs": args.runs, "steps": args.steps}
    for task, env_id in TASKS.items():
        report[task] = {
            "single": single(task, env_id, args.steps, args.runs),
            "vector": vector(task, args.envs, args.steps // 4, args.runs),
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
