#!/usr/bin/env python3
"""Table and plot of docs/experiments/scalability.sh's results: python3 docs/experiments/plot_scalability.py OUT_DIR PNG."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

out, png = Path(sys.argv[1]), sys.argv[2]
methods = ["mpc", "random-walk", "mcts", "rtdp"]


def load(prefix, values):
    rows = {}
    for v in values:
        f = out / f"{prefix}-{v}.json"
        if f.exists():
            r = json.loads(f.read_text())
            rows[v] = {m["name"]: m for m in r["methods"]}
    return rows


sweeps = [("N", "lookahead N (n = 100)", load("N", range(1, 9))),
          ("n", "trials n (N = 4)", load("n", [10, 30, 100, 300, 1000]))]
fig, axes = plt.subplots(2, 2, figsize=(11, 8))
for col, (key, label, rows) in enumerate(sweeps):
    print(f"\n{label}")
    print(f"{key:>5} " + " ".join(f"{m:>22}" for m in methods))
    for v, ms in rows.items():
        cells = [f"{ms[m]['overall']['utilization']:.4f} {ms[m]['ms_per_decision']['median']:8.2f}ms" for m in methods]
        print(f"{v:>5} " + " ".join(f"{c:>22}" for c in cells))
    for m in methods:
        xs = list(rows)
        axes[0][col].plot(xs, [rows[x][m]["overall"]["utilization"] for x in xs], marker="o", label=m)
        axes[1][col].plot(xs, [rows[x][m]["ms_per_decision"]["median"] for x in xs], marker="o", label=m)
    axes[0][col].set_title(f"utilization vs {label}")
    axes[1][col].set_title(f"median ms per decision vs {label}")
    axes[1][col].set_xlabel(label)
    if key == "n":
        for r in (0, 1):
            axes[r][col].set_xscale("log")
    axes[0][col].legend()
fig.tight_layout()
fig.savefig(png, dpi=110)
print(f"\nwrote {png}")
