"""Render procedural hospital layouts (seeds 0..3) side by side to a PNG.

Usage: ``python benchmarks/render_hospital_layouts.py [out.png] [first_seed]``
(default ``hospital_layouts.png``, seeds 0..3). Walls black, furniture grey, places labelled.
"""

from __future__ import annotations

import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ptdrl.envs.world.hospital import generate_hospital_layout


def main() -> None:
    out = sys.argv[1] if len(sys.argv) > 1 else "hospital_layouts.png"
    first = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    seeds = list(range(first, first + 4))
    fig, axes = plt.subplots(1, len(seeds), figsize=(6 * len(seeds), 11.5))
    for ax, seed in zip(axes, seeds, strict=True):
        t0 = time.perf_counter()
        layout = generate_hospital_layout(seed)
        dt = time.perf_counter() - t0
        occ = layout.occupied
        h, w = occ.shape
        res, (ox, oy) = layout.resolution, layout.origin
        img = np.where(occ, 0.0, 1.0)
        ax.imshow(
            img,
            origin="lower",
            cmap="gray",
            vmin=0,
            vmax=1,
            extent=(ox, ox + w * res, oy, oy + h * res),
            interpolation="nearest",
        )
        for f in layout.furniture:
            x0, y0, x1, y1 = f.rect
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="tab:brown", lw=0))
        for s in layout.corridor_sections:
            ax.plot([s.start[0], s.end[0]], [s.start[1], s.end[1]], color="tab:green", lw=0.8)
        for s in layout.cart_sections:
            ax.plot([s.start[0], s.end[0]], [s.start[1], s.end[1]], color="tab:orange", lw=0.8)
        for name, (x, y) in layout.places.items():
            color = "tab:blue" if name.startswith("corridor") else "tab:red"
            ax.plot(x, y, "o", ms=2.5, color=color)
            label = name.replace("_room_", ":").replace("ward_", "")
            ax.annotate(label, (x, y), fontsize=5.5, color=color, ha="center", va="bottom")
        ax.set_title(f"seed {seed}: {len(layout.rooms)} rooms, {dt * 1e3:.0f} ms", fontsize=10)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
