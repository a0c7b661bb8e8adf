"""Each job's PTDRL set usage over all contexts (step-weighted), from its evaluation's results.md.

python set_usage.py <multirun folder> [<more multirun folders> ...]
"""

import sys
from pathlib import Path

SECTION = "## Parameter-set usage per ground-truth context"


def usage(results_md: Path) -> tuple[str, dict[str, float]]:
    """The PTDRL method's name and its share of steps per set name, all contexts pooled."""
    lines = results_md.read_text().splitlines()
    start = lines.index(SECTION)
    header = [c.strip() for c in lines[start + 2].strip("|").split("|")]
    steps_by_set: dict[str, float] = {}
    name = ""
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        if not cells[0].startswith("PTDRL"):
            continue
        name, steps = cells[0], float(cells[2])
        for set_name, share in zip(header[3:], cells[3:], strict=True):
            steps_by_set[set_name] = steps_by_set.get(set_name, 0.0) + steps * float(share)
    total = sum(steps_by_set.values())
    return name, {k: v / total for k, v in steps_by_set.items() if v > 0}


if __name__ == "__main__":
    for sweep in sys.argv[1:]:
        for job in sorted(Path(sweep).glob("[0-9]*"), key=lambda p: int(p.name)):
            overrides = (job / ".hydra" / "overrides.yaml").read_text().split("\n")
            tag = " ".join(o[2:] for o in overrides if o.startswith("- params") or "seed" in o)
            name, shares = usage(job / "evaluate" / "results.md")
            text = ", ".join(
                f"{k} {v:.2f}" for k, v in sorted(shares.items(), key=lambda kv: -kv[1])
            )
            print(f"{tag}: {name}: {text}")
