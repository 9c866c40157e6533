"""RLlib on Mason's environments, through `python/examples/rllib_ppo.py` as a user runs it: PPO
sampling with two env runners on a local Ray cluster. Ray is a large install and starts processes,
so this is opt-in:

    pip install 'ray[rllib]' torch && MASON_RAY=1 pytest python/tests/test_rllib.py -s  # about a minute
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not os.environ.get("MASON_RAY"), reason="starts a Ray cluster: set MASON_RAY=1")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rllib_ppo.py"


def test_rllib_ppo_samples_with_two_env_runners_and_trains(tmp_path):
    pytest.importorskip("ray.rllib")
    args = ["--env", "mason/PathFinding-v0", "--env-runners", "2", "--iterations", "3", "--batch", "2000"]
    done = subprocess.run(
        [sys.executable, str(EXAMPLE), *args, "--out", str(tmp_path)], capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [json.loads(line) for line in (tmp_path / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3]
    # Every iteration sampled its batch from the runners, and episodes ended with finite returns.
    steps = [r["env_steps"] for r in rows]
    assert steps[0] >= 2000 and all(b - a >= 2000 for a, b in zip(steps, steps[1:])), rows
    assert all(r["episode_return_mean"] is not None and r["episode_return_mean"] < 0 for r in rows), rows
    print(f"\nRLlib PPO, 2 env runners: {steps[-1]:.0f} steps in {rows[-1]['wall_s']} s")
