"""Compare thread_replay.sh's runs: per precision, the 2-thread run's checkpoint against the
1-thread run's: which network and optimizer tensors differ, and the first replay-buffer row
where each stored field differs (the rows written so far; the rest of the storage is unset).

    python docs/results/2026-12-24_throughput_before_after/thread_replay_compare.py OUT..."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import torch


def tensors(x: object, prefix: str = "") -> Iterator[tuple[str, torch.Tensor]]:
    """Every tensor of a nested checkpoint, by its path."""
    if isinstance(x, torch.Tensor):
        yield prefix, x
    elif isinstance(x, dict):
        for k, v in x.items():
            yield from tensors(v, f"{prefix}/{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            yield from tensors(v, f"{prefix}/{i}")


def compare(a_path: Path, b_path: Path) -> None:
    a, b = (torch.load(p, weights_only=False) for p in (a_path, b_path))
    learner = [
        k
        for part in ("actor", "loss_module", "optimizer")
        for k, v in tensors(a[part], part)
        if not torch.equal(v, dict(tensors(b[part], part))[k])
    ]
    print(f"  networks and optimizer: {len(learner)} tensors differ {learner[:3]}")
    sa, sb = a["buffer"]["_storage"], b["buffer"]["_storage"]
    n = int(sa["_len"])
    fb = dict(tensors(sb["_storage"]))
    for key, x in tensors(sa["_storage"]):
        same = (x[:n] == fb[key][:n]).reshape(n, -1).all(1)
        bad = (~same).nonzero()
        first = int(bad[0]) if len(bad) else None
        print(f"  buffer {key}: first differing row {first} of {n}")


if __name__ == "__main__":
    for out in map(Path, sys.argv[1:]):
        for precision in ("fp32", "bf16"):
            a, b = (out / f"{precision}_t{t}" / "checkpoint.pt" for t in (2, 1))
            if a.exists() and b.exists():
                print(f"{out} {precision}: 2 threads against 1")
                compare(a, b)
