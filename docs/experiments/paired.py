#!/usr/bin/env python3
"""Window-by-window comparison of methods from `packline eval --per-window` files.

    python3 docs/experiments/paired.py RUN.csv [LABEL=RUN2.csv ...] --against M [--block B]

`eval` itself compares every method with `policy` (or `--against`) inside one run; this script
does the same for any reference and for runs made apart (the same stream, windows and seed):
the relative gain in mean utilization overall and in Shift, its 95% interval, and the windows
each is ahead and behind in. The interval is eval's own (intervals.py: a paired t interval over
blocks of windows, the windows whose starts fall in the same stretch of `--block` parcels,
default 100, the window length: windows at stride 1 share 99 of 100 parcels and are not
independent), so its numbers are eval's to rounding. `LABEL=RUN.csv` names the one method of
that run LABEL, so that two runs of the same method with other flags (`mpc` and `mpc --forecast
4`) can be compared. Standard library only.
"""
import argparse
import csv
import sys

import intervals


def load(paths):
    """Per method, its utilization by window; and whether each window is in Shift. A path
    `LABEL=FILE` gives FILE's one method the name LABEL."""
    runs, shift = {}, {}
    for arg in paths:
        label, _, path = arg.rpartition("=")
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if label and len({row["method"] for row in rows}) > 1:
            sys.exit(f"{arg}: a label names a run of one method, and {path} holds several")
        for row in rows:
            w = int(row["window"])
            s = row["shift"] == "true"
            if shift.setdefault(w, s) != s:
                sys.exit(f"{path}: window {w}: Shift differs between the files")
            runs.setdefault(label or row["method"], {})[w] = float(row["utilization"])
    return runs, shift


def gain(m, r, blocks):
    """m and r by window, blocks[i] window i's block (windows of a block next to each other)."""
    g = intervals.t_interval(m, r, blocks)
    if g is None:
        return None
    rel, lo, hi, k = g
    return rel, lo, hi, sum(a > b for a, b in zip(m, r)), sum(a < b for a, b in zip(m, r)), len(m), k


def cell(g):
    if g is None:
        return "no windows"
    rel, lo, hi, ahead, behind, n, k = g
    return f"{rel * 100:+.2f}% [{lo * 100:+.2f}%, {hi * 100:+.2f}%] ahead {ahead} / behind {behind} of {n} ({k} blocks)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--against", required=True)
    ap.add_argument("--block", type=int, default=100, help="block length in parcels (>= the window)")
    a = ap.parse_args()
    runs, shift = load(a.files)
    if a.against not in runs:
        sys.exit(f"--against {a.against}: not in the files ({', '.join(runs)})")
    ref = runs[a.against]
    for name, res in runs.items():
        if name == a.against:
            continue
        if res.keys() != ref.keys():
            sys.exit(f"{name} and {a.against} were run on different windows")
        out = []
        for only_shift in (False, True):
            ws = sorted(w for w in ref if shift[w] or not only_shift)
            blocks = [w // max(a.block, 1) for w in ws]
            out.append(cell(gain([res[w] for w in ws], [ref[w] for w in ws], blocks)))
        print(f"{name} vs {a.against}: overall {out[0]}; Shift {out[1]}")


if __name__ == "__main__":
    main()
