"""Peer for `mason bench td3`: gradient steps/s of stable-baselines3's TD3 update with the seed's
settings (batch 256, observation 80, action 7, 400-300 networks) on 1 and 2 PyTorch threads.

    python3 -m venv /tmp/sb3 && /tmp/sb3/bin/pip install torch stable-baselines3
    /tmp/sb3/bin/python benches/peers/sb3_td3_update.py [--runs 5] [--threads 1,2] [--no-matmul]

`mason bench td3 --peer-python PY` calls it once a round with `--runs 1`, between its own runs, so
a shared machine's drift falls on both alike.
"""

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3


class Seed(gym.Env):
    """Spaces of the seed's placement task; the update never steps it."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (80,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(80, np.float32), {}

    def step(self, action):
        return np.zeros(80, np.float32), 0.0, False, False, {}


def matmul_gflops_1_thread(dtype):
    """GFLOP/s of the update's dominant product, 256 x 400 by 400 x 300, on one thread (best of
    three runs of 200), as `mason bench td3` measures its own: PyTorch's bf16 runs on oneDNN's
    AVX-512-BF16 or AMX kernels where the CPU has them, the ceiling a native bf16 path could reach."""
    torch.set_num_threads(1)
    a, b = torch.ones(256, 400, dtype=dtype), torch.ones(400, 300, dtype=dtype)
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(200):
            a @ b
        best = max(best, 2 * 256 * 400 * 300 * 200 / (time.perf_counter() - start) / 1e9)
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5,
                        help="timed runs of 100 gradient steps per thread count (0: the products' figures only)")
    parser.add_argument("--threads", default="1,2", help="PyTorch thread counts, comma-separated")
    parser.add_argument("--no-matmul", action="store_true", help="leave out the lone products' GFLOP/s")
    args = parser.parse_args()
    results = {}
    if not args.no_matmul:
        results["matmul_256x400x300_gflops_1_thread"] = {
            "f32": matmul_gflops_1_thread(torch.float32), "bf16": matmul_gflops_1_thread(torch.bfloat16)}
    for threads in (int(t) for t in args.threads.split(",") if args.runs > 0):
        torch.set_num_threads(threads)
        model = TD3("MlpPolicy", Seed(), buffer_size=10_000, learning_starts=0, batch_size=256,
                    policy_kwargs=dict(net_arch=[400, 300]), learning_rate=1e-4, seed=0, device="cpu")
        rng = np.random.default_rng(0)
        for _ in range(5000):
            model.replay_buffer.add(rng.standard_normal((1, 80)).astype(np.float32),
                                    rng.standard_normal((1, 80)).astype(np.float32),
                                    rng.uniform(-1, 1, (1, 7)).astype(np.float32),
                                    rng.standard_normal(1).astype(np.float32), np.zeros(1), [{}])
        model._logger = __import__("stable_baselines3.common.logger", fromlist=["x"]).configure(None, [""])
        model.train(gradient_steps=20, batch_size=256)
        rates = []
        for _ in range(args.runs):
            start = time.perf_counter()
            model.train(gradient_steps=100, batch_size=256)
            rates.append(100 / (time.perf_counter() - start))
        results[f"threads_{threads}"] = {"gradient_steps_per_s_median": statistics.median(rates), "runs": rates}
    print(json.dumps({"peer": "stable-baselines3 TD3.train", "torch": torch.__version__, **results}, indent=1))


if __name__ == "__main__":
    main()
