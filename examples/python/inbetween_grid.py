"""A grid of in-between renders of a photo pair: front and side views at t = 0 ... 1.

    python3 examples/python/inbetween_grid.py [A B] [-o grid.png]
"""

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np

import facetween as ft
from _photos import parse

args = parse(__doc__, "inbetween_grid.png")
pair = ft.Pipeline().prepare(args.a, args.b)
ts = np.linspace(0.0, 1.0, 6)
views = ["front", "side"]
fig, axes = plt.subplots(len(views), len(ts), figsize=(2 * len(ts), 2.2 * len(views)))
for row, view in enumerate(views):
    for col, t in enumerate(ts):
        ax = axes[row, col]
        ax.imshow(pair.render(float(t), view=view, size=256))
        ax.set_axis_off()
        if row == 0:
            ax.set_title(f"t = {t:.1f}")
fig.suptitle(f"{args.a.name} -> {args.b.name}")
fig.tight_layout()
args.out.parent.mkdir(parents=True, exist_ok=True)
fig.savefig(args.out, dpi=100)
print(f"wrote {args.out}")
