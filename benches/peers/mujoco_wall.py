"""Peer benchmark: the `wall` scene of `mason bench physics` in MuJoCo, on the same machine.

Same layout as `mason_sim::scenarios::running_bond` (blocks 0.30 x 0.20 x 0.10 m, 3 kg, lying
flat, courses shifted by a quarter block every other course, walls 1 m apart, 10 courses of 10),
240 Hz, 5 s, one thread. Prints JSON like `mason bench physics`.

    pip install mujoco==4.0.0
    python3 benches/peers/mujoco_wall.py --blocks 100 1000 --runs 3
"""

import argparse
import json
import statistics
import time

import mujoco
import numpy as np


def wall_xml(blocks: int) -> str:
    walls, courses, per_course = (1, 2, max(1, (blocks + 1) // 2)) if blocks <= 10 else (
        (1, 10, (blocks + 9) // 10) if blocks <= 100 else ((blocks + 99) // 100, 10, 10))
    bodies = []
    for w in range(walls):
        for c in range(courses):
            shift = 0.075 if c % 2 == 1 else 0.0
            for b in range(per_course):
                x, y, z = 0.5 + shift + 0.3 * b, float(w), 0.05 + 0.1 * c
                bodies.append(
                    f'<body pos="{x} {y} {z}"><freejoint/>'
                    f'<geom type="box" size="0.15 0.1 0.05" mass="3" friction="0.8"/></body>')
    return f"""<mujoco>
  <option timestep="{1 / 240}"/>
  <worldbody>
    <geom type="plane" size="50 50 0.1" friction="0.8"/>
    {''.join(bodies)}
  </worldbody>
</mujoco>"""


def run(blocks: int, seconds: float) -> dict:
    model = mujoco.MjModel.from_xml_string(wall_xml(blocks))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = data.xpos[1:].copy()
    steps = round(seconds * 240)
    t0 = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    cpu_s = time.process_time() - t0
    moved = np.linalg.norm(data.xpos[1:] - start, axis=1).max() * 1e3
    return {"blocks": model.nbody - 1, "cpu_s": cpu_s, "max_displacement_mm": float(moved)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--blocks", type=int, nargs="+", default=[10, 100, 1000])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    out = {"peer": f"mujoco {mujoco.__version__}", "wall": []}
    for blocks in args.blocks:
        runs = [run(blocks, args.seconds) for _ in range(args.runs)]
        out["wall"].append({
            "blocks": runs[0]["blocks"],
            "cpu_s": {"median": statistics.median(r["cpu_s"] for r in runs), "runs": [r["cpu_s"] for r in runs]},
            "max_displacement_mm": runs[0]["max_displacement_mm"],
        })
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
