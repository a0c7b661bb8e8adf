#!/usr/bin/env bash
# Issue 21 item 5's CUDA checks as one command for the device tool (README, "The CUDA path"):
#   bash tools/device_wheels.sh                                  # here, once
#   device run: command "bash benchmarks/device_check.sh", carry ["device_wheels"], timeout_s 590
# (the steps' limits add up to 560 s)
# Installs the carried wheels into /tmp (the image lacks torchrl, tensordict, Hydra, Gymnasium),
# then runs, each under its own time limit (a failed step is reported and the next one runs):
# the imports (torchrl's C++ extension included), benchmarks/env_step.py up to B = 8,192,
# benchmarks/device_agreement.py (CPU against CUDA trajectories) and benchmarks/ddqn_throughput.py
# (a short DDQN training on the GPU). Everything it prints also goes to $OUT/device_check.txt.
# A dry run here: DEVICE=cpu PYTHON=.venv/bin/python BATCHES="16 64" WHEELS= bash benchmarks/device_check.sh
set -u
device="${DEVICE:-cuda}"
py="${PYTHON:-python3}"
batches="${BATCHES:-64 512 2048 8192}"
out="${OUT:-/tmp/device_check}"
mkdir -p "$out"
log="$out/device_check.txt"
: >"$log"
wheels="${WHEELS-device_wheels}" # (WHEELS= for a dry run with a venv that has them)
lib=/tmp/ptdrl_pylib
step() {
    local name=$1 limit=$2
    shift 2
    echo "== $name (limit ${limit} s): $*" | tee -a "$log"
    local start
    start=$(date +%s)
    timeout "$limit" "$@" 2>&1 | grep -v -E "Warning|warn\(|^  check\(" | tee -a "$log"
    echo "== $name: rc ${PIPESTATUS[0]}, $(($(date +%s) - start)) s" | tee -a "$log"
}
export PYTHONPATH="$PWD"
if [ -n "$wheels" ]; then
    step wheels 60 "$py" -m pip install -q --no-deps --no-index --target "$lib" "$wheels"/*.whl
    export PYTHONPATH="$PWD:$lib"
fi
step machine 20 bash -c "nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; nproc"
step imports 60 "$py" -c "import torch, torchrl, tensordict, hydra, ptdrl.envs.nav_env
print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), 'torchrl', torchrl.__version__)
from torchrl._torchrl import SumSegmentTreeFp32; print('torchrl C++ extension: ok')"
# shellcheck disable=SC2086  # (the batch sizes are words)
step env_step 180 "$py" benchmarks/env_step.py --device "$device" --batch $batches --steps 30
step agreement 100 "$py" benchmarks/device_agreement.py --device "$device" --batch 64 --steps 300
step ddqn 140 "$py" benchmarks/ddqn_throughput.py --device "$device" --batch 64 256 --batches 4
