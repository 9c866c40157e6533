#!/usr/bin/env bash
# The GPU checks of the throughput issue, as one prepared script for a device session: prints one
# JSON object with the GPU, `mason bench td3` on it beside the CPU in the same run, and a short
# path-finding training with the networks on the GPU (steps/s, training included).
#
#   bash benches/gpu.sh > gpu.json
#
# The device machines reach no registry, so build the binary where cargo can fetch and carry it:
#   cargo build --release --locked -p mason-cli --features cuda && strip -o mason-cuda target/release/mason
#   MASON=./mason-cuda bash benches/gpu.sh        (on the device; `run` with carry: ["mason-cuda"])
# burn's CUDA backend loads libcuda and NVRTC at run time: no CUDA toolkit is needed to build. But
# its build script (cubecl-cuda 0.11 → cubecl-llvm's `nvptx` → tracel-llvm-bundler 23.1.0-4)
# downloads a prebuilt LLVM from GitHub into ~/.local/share/tracel/ the first time, so build where
# GitHub is reachable (not on a machine that reaches only the package registries).
set -euo pipefail
cd "$(dirname "$0")/.."
mason=${MASON:-}
if [ -z "$mason" ]; then
  cargo build --release --locked -p mason-cli --features cuda >&2
  mason=target/release/mason
fi
gpu=$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi")
td3_gpu=$("$mason" bench td3 --device cuda --runs 5 --steps 200 --threads 1)
td3_cpu=$("$mason" bench td3 --runs 3 --steps 50 --threads 1,2)
run=$(mktemp -d)
started=$(date +%s.%N)
train=$("$mason" train --task path-finding --preset paper --steps 20480 --device cuda --dir "$run/path-finding")
finished=$(date +%s.%N)
python3 - "$gpu" "$td3_gpu" "$td3_cpu" "$train" "$started" "$finished" <<'PY'
import json, sys
gpu, td3_gpu, td3_cpu, train, started, finished = sys.argv[1:]
train = json.loads(train)
print(json.dumps({
    "gpu": gpu.strip(),
    "bench_td3_cuda": json.loads(td3_gpu),
    "bench_td3_cpu": json.loads(td3_cpu),
    "train_path_finding_cuda": {"summary": train, "wall_s": float(finished) - float(started),
                                "steps_per_s": train["steps"] / train["time_s"]},
    "target_gradient_steps_per_s": 2000,
}, indent=1))
PY
