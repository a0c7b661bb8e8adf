"""A picture of a spread pool (map.pool.every: spread): the composite map of the 16-building pool
of +study=generalisation, each building's index, and where the 64 envs of a DDQN batch start
(env i in building i mod 16) with their people. Writes layout.png into <out>.

    python layout.py <out>
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.build import load_map_pool

SEEDS = (0, 1, 2, *range(4, 17))  # building 3 is in no pool: the unseen building


def main(out: Path) -> None:
    maps = ", ".join(f"{{seed: {s}}}" for s in SEEDS)
    pool = f"{{every: spread, maps: [{maps}]}}"
    cfg = compose_config("nav", [f"map.pool={pool}", "env.compile=false"])
    [whole] = load_map_pool(cfg["map"], cfg["robot"]["radius"])
    env = make_nav_env(cfg, batch_size=64, seed=0, pool=[whole])
    occ, fields, world = whole.occ_map, whole.fields, env.world
    w, h = occ.size_m
    fig, ax = plt.subplots(figsize=(9, 9 * h / w))
    ax.imshow(occ.occupied.numpy(), origin="lower", cmap="gray_r", extent=(0, w, 0, h))
    people = world.crowd.pos.reshape(-1, 2).numpy()
    ax.plot(people[:, 0], people[:, 1], ".", color="C1", ms=1.5, label="people (20 per env)")
    start = world.robot.pos.numpy()
    ax.plot(start[:, 0], start[:, 1], "o", color="C0", ms=3, label="robots (64 envs)")
    goal = world.goal_xy.numpy()
    ax.plot(goal[:, 0], goal[:, 1], "x", color="C3", ms=4, label="their goals")
    for t in range(fields.num_tiles):
        x0, y0 = fields.tile_origin[t].tolist()
        ax.text(x0, y0, f"{t}: seed {SEEDS[t]}", color="C2", fontsize=7, va="top")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("map.pool.every: spread, 16 procedural hospitals (env i in building i mod 16)")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "layout.png", dpi=130)
    print(f"{occ.name}: {occ.shape} cells, {fields.num_goals} goals, {fields.columns} columns")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
