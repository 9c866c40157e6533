"""The README's Python block, run as written: it cannot drift from the package again."""

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def readme_python_block() -> str:
    section = (ROOT / "README.md").read_text(encoding="utf-8").split("\n## Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readmes_python_block_runs_as_written():
    code = readme_python_block()
    assert "mason.settle" in code and "policy.act" in code
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        scope: dict = {}
        exec(compile(code, "README.md (Python block)", "exec"), scope)
    finally:
        os.chdir(here)
    assert scope["report"]["stable"] and scope["built"]["stable"]
    assert scope["action"].shape == scope["env"].action_space.shape
