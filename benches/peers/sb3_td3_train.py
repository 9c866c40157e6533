"""Peer for `mason bench train`: environment steps/s of stable-baselines3's TD3 training on a Mason
task through the `mason` wheel, with the paper's settings (python/examples/sb3_td3.py), training
included. Prints JSON (the median of `--runs` runs).

    pip install mason-*.whl torch stable-baselines3
    python benches/peers/sb3_td3_train.py --task path-finding --steps 20480 --runs 3 --threads 1
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import mason  # noqa: F401 (registers the ids)
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "examples"))
from sb3_td3 import seed_hyperparameters  # noqa: E402

IDS = {"path-finding": "mason/PathFinding-v0", "place-gnd": "mason/Place-gnd-v0", "place-air": "mason/Place-air-v0"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="path-finding", choices=sorted(IDS))
    parser.add_argument("--steps", type=int, default=20_480)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rates = []
    for run in range(args.runs):
        env = gym.make(IDS[args.task])
        n = env.action_space.shape[0]
        model = TD3("MlpPolicy", env, action_noise=NormalActionNoise(np.zeros(n), 0.01 * np.ones(n)), seed=run,
                    device="cpu", verbose=0, **seed_hyperparameters(args.steps))
        started = time.perf_counter()
        model.learn(total_timesteps=args.steps, progress_bar=False)
        rates.append(args.steps / (time.perf_counter() - started))
    print(json.dumps({"peer": "stable-baselines3 TD3.learn", "torch": torch.__version__, "task": IDS[args.task],
                      "threads": args.threads, "steps_per_s": {"median": statistics.median(rates), "runs": rates}}))


if __name__ == "__main__":
    main()
