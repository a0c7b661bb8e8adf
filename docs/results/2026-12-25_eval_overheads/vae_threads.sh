#!/usr/bin/env bash
# The vae stage (experiments/vae.py) on the default collection, one epoch on all its episodes,
# with 1 and with 2 fixed torch threads (follow_load=false) in alternating runs: wall seconds
# of each whole run, and whether the weights of the runs are the same.
#   bash docs/results/2026-12-25_eval_overheads/vae_threads.sh COLLECT OUT [ROUNDS] [OVERRIDE ...]
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
collect="$(cd "$1" && pwd)"
out="$2"
rounds="${3:-2}"
shift 3 || true
cd "$repo"
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
    for threads in 1 2; do
        name="t${threads}_$round"
        start=$(date +%s.%N)
        .venv/bin/python experiments/vae.py inputs.collect="$collect" vae.max_epochs=1 \
            vae.num_threads="$threads" vae.follow_load=false progress=false "$@" \
            hydra.run.dir="$out/$name" >"$out/$name.log" 2>&1
        end=$(date +%s.%N)
        awk -v n="$name" -v a="$start" -v b="$end" 'BEGIN { printf "%s %.1f\n", n, b - a }' \
            | tee -a "$out/times.txt"
    done
done
"$repo/.venv/bin/python" - "$out" <<'PY'
import sys
from pathlib import Path

import torch

out = Path(sys.argv[1])
runs = sorted(out.glob("t*_*/"))
ref = torch.load(runs[0] / "vae.pt", map_location="cpu", weights_only=False)["state_dict"]
for run in runs[1:]:
    got = torch.load(run / "vae.pt", map_location="cpu", weights_only=False)["state_dict"]
    differ = [k for k, v in ref.items() if not torch.equal(v, got[k])]
    print(f"{run.name} against {runs[0].name}: {len(differ)} of {len(ref)} tensors differ")
PY
