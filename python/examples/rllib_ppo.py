"""Train with Ray RLlib on a Mason task, sampling with several env runners: the way to outgrow one
machine. On one machine `ray.init()` starts a local cluster; on a real one start Ray on each node
(`ray start --head`, then `ray start --address HEAD:6379`) and pass `--address auto`: the same
script then spreads its env runners over every node.

    pip install mason-*.whl 'ray[rllib]' torch
    python python/examples/rllib_ppo.py --env mason/PathFinding-v0 --env-runners 2 --iterations 10

Prints one JSON line per training iteration (environment steps so far, mean episode return, wall
time) and writes them to `--out`/progress.jsonl.
"""

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.tune.registry import register_env


def make_env(config: dict):
    import mason  # noqa: F401  (registers the ids inside each env runner's process)

    return gym.make(config["id"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="mason/PathFinding-v0", help="a Gymnasium id from `mason.ENV_IDS`")
    parser.add_argument("--env-runners", type=int, default=2, help="sampling processes")
    parser.add_argument("--envs-per-runner", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--batch", type=int, default=4000, help="environment steps per iteration")
    parser.add_argument(
        "--address", default=None, help="a running Ray cluster (`auto`); default: start a local one"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/rllib-ppo"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    register_env("mason", make_env)
    config = (
        PPOConfig()
        .environment("mason", env_config={"id": args.env})
        .env_runners(
            num_env_runners=args.env_runners,
            num_envs_per_env_runner=args.envs_per_runner,
            num_cpus_per_env_runner=1,
        )
        .training(
            train_batch_size_per_learner=args.batch, minibatch_size=256, num_epochs=10, lr=3e-4, gamma=0.99
        )
        .rl_module(model_config={"fcnet_hiddens": [256, 256]})
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    started = time.perf_counter()
    with open(args.out / "progress.jsonl", "w") as log:
        for i in range(args.iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            number = lambda v: None if v is None else round(float(v), 4)  # numpy scalars to JSON
            row = {
                "iteration": i + 1,
                "env_steps": number(
                    result.get(
                        "num_env_steps_sampled_lifetime", runners.get("num_env_steps_sampled_lifetime")
                    )
                ),
                "episode_return_mean": number(runners.get("episode_return_mean")),
                "episodes": number(runners.get("num_episodes")),
                "wall_s": round(time.perf_counter() - started, 1),
            }
            print(json.dumps(row), flush=True)
            log.write(json.dumps(row) + "\n")
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
