"""Plot training curves (packline train's OUT.curve.csv) one after another on a wall-time axis.

    python3 docs/experiments/plot_curves.py OUT.png TITLE LABEL=CURVE.csv [LABEL=CURVE.csv ...]

Each curve's validation utilization is drawn against the wall time since the first curve
started: a fine-tune or distillation step begins where the step before it ended. Needs
matplotlib.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    out, title, *steps = sys.argv[1:]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    offset = 0.0
    for step in steps:
        label, path = step.split("=", 1)
        xs, ys, end = [], [], 0.0
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                t = float(row["elapsed_s"])
                end = max(end, t)
                if row["validation_utilization"]:
                    xs.append((offset + t) / 60.0)
                    ys.append(float(row["validation_utilization"]))
        ax.plot(xs, ys, marker=".", linewidth=1, label=label)
        offset += end
    ax.set_xlabel("wall time on one core (minutes, steps back to back)")
    ax.set_ylabel("validation utilization (greedy)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
