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
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "examples"))
from sb3_td3 import seed_hyperparameters  # noqa: E402

IDS = {"path-finding": "mason/PathFinding-v0", "place-gnd": "mason/Place-gnd-v0", "place-air": "mason/Place-air-v0"}


class Clock(BaseCallback):
    """Seconds since the start of training at every `every` environment steps, to show whether
    the rate holds over a long run."""

    def __init__(self, every: int):
        super().__init__()
        self.every, self.started, self.seconds_at = every, time.perf_counter(), {}

    def _on_step(self) -> bool:
        if self.every and self.num_timesteps % self.every == 0:
            self.seconds_at[self.num_timesteps] = time.perf_counter() - self.started
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="path-finding", choices=sorted(IDS))
    parser.add_argument("--steps", type=int, default=20_480)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--every", type=int, default=0, help="also report the time at every N steps (0: off)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rates, seconds_at = [], []
    for run in range(args.runs):
        env = gym.make(IDS[args.task])
        n = env.action_space.shape[0]
        model = TD3("MlpPolicy", env, action_noise=NormalActionNoise(np.zeros(n), 0.01 * np.ones(n)), seed=run,
                    device="cpu", verbose=0, **seed_hyperparameters(args.steps))
        clock = Clock(args.every)
        model.learn(total_timesteps=args.steps, progress_bar=False, callback=clock)
        rates.append(args.steps / (time.perf_counter() - clock.started))
        seconds_at.append(clock.seconds_at)
    print(json.dumps({"peer": "stable-baselines3 TD3.learn", "torch": torch.__version__, "task": IDS[args.task],
                      "threads": args.threads, "steps_per_s": {"median": statistics.median(rates), "runs": rates},
                      **({"seconds_at_steps": seconds_at} if args.every else {})}))


if __name__ == "__main__":
    main()
