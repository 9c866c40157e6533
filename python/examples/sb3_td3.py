"""Train stable-baselines3's TD3 on a Mason task with the seed's exact hyperparameters (design §6),
evaluating on the 100 unseen structures as it goes.

    pip install mason-*.whl 'stable-baselines3>=2.4'
    python python/examples/sb3_td3.py --env mason/PathFinding-v0 --steps 200000 --out runs/sb3-pf
    python python/examples/sb3_td3.py --env mason/Place-gnd-Goal-v0 --her --steps 1000000

Writes `eval.csv` (steps, mean and median final error, success rate), `summary.json` and the model
to `--out`; prints the summary. The same task trains in Rust with `mason train`, for comparison.
"""

import argparse
import csv
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import mason
import numpy as np
from stable_baselines3 import TD3, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise


def seed_hyperparameters(total_steps: int) -> dict:
    """design §6: the seed's TD3 settings; the rest are SB3's defaults (policy delay 2, target policy
    noise 0.2 clipped at 0.5, tau 0.005, Adam)."""

    def learning_rate(progress_remaining: float) -> float:
        # 1e-4, multiplied by 1/sqrt(10) every 5 M steps.
        done = (1.0 - progress_remaining) * total_steps
        return 1e-4 * (1 / math.sqrt(10)) ** math.floor(done / 5_000_000)

    return dict(
        gamma=0.99,
        buffer_size=500_000,
        learning_starts=4_096,
        batch_size=256,
        train_freq=1_024,
        gradient_steps=100,
        learning_rate=learning_rate,
        policy_kwargs={"net_arch": [400, 300]},
    )


def evaluate(model, env_id: str, episodes: int) -> dict:
    env = gym.make(env_id)
    errors = []
    for seed in list(mason.EVAL_SEEDS)[:episodes]:
        obs, _ = env.reset(seed=seed)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                errors.append(info["final_error_m"])
                break
    errors = np.array(errors)
    return {
        "mean_final_error_m": float(errors.mean()),
        "median_final_error_m": float(np.median(errors)),
        "success_rate_1cm": float((errors < 0.01).mean()),
    }


class Evaluation(BaseCallback):
    """Evaluates every `every` steps on the unseen structures and appends to eval.csv."""

    def __init__(self, env_id: str, every: int, episodes: int, path: Path):
        super().__init__()
        self.env_id, self.every, self.episodes, self.path = env_id, every, episodes, path
        self.rows, self.started = [], time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            row = {"steps": self.num_timesteps, **evaluate(self.model, self.env_id, self.episodes)}
            row["wall_s"] = round(time.perf_counter() - self.started, 1)
            self.rows.append(row)
            with open(self.path, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(row))
                writer.writeheader()
                writer.writerows(self.rows)
            print(json.dumps(row), flush=True)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="mason/PathFinding-v0", help="a Gymnasium id from `mason.ENV_IDS`")
    parser.add_argument("--steps", type=int, default=200_000, help="environment steps to train")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--her", action="store_true", help="hindsight relabelling (a ...Goal-v0 id)")
    parser.add_argument("--eval-every", type=int, default=10_240, help="steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=100, help="unseen structures per evaluation")
    parser.add_argument("--out", type=Path, default=Path("runs/sb3-td3"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    env = gym.make(args.env)
    n = env.action_space.shape[0]
    extra = {}
    if args.her:
        extra = dict(replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs={"n_sampled_goal": 4})
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    model = TD3(
        policy,
        env,
        action_noise=NormalActionNoise(np.zeros(n), 0.01 * np.ones(n)),
        seed=args.seed,
        device="cpu",
        verbose=0,
        **seed_hyperparameters(args.steps),
        **extra,
    )
    started = time.perf_counter()
    callback = Evaluation(args.env, args.eval_every, args.eval_episodes, args.out / "eval.csv")
    model.learn(total_timesteps=args.steps, callback=callback, progress_bar=False)
    wall_s = time.perf_counter() - started
    model.save(args.out / "model")
    summary = {
        "env": args.env,
        "steps": args.steps,
        "her": args.her,
        "wall_s": round(wall_s, 1),
        "steps_per_s": round(args.steps / wall_s, 1),
        **evaluate(model, args.env, args.eval_episodes),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
