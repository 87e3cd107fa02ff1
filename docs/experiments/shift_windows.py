#!/usr/bin/env python3
"""Writes a run's Shift windows as a stream of their own, one window after another.

    shift_windows.py PER_WINDOW.csv STREAM.csv WINDOW OUT.csv

PER_WINDOW.csv is an `eval --per-window` file of STREAM.csv evaluated with `--window WINDOW
--stride 1` (any one method's rows will do); OUT.csv gets the parcels of each window it marks
`shift`, in window order, so that `eval --stream OUT.csv --window WINDOW --stride WINDOW`
evaluates exactly those windows (each starts from an empty bin, as in the full run). The
headroom runs of docs/lab/2026-12-24-results.md use it to try costly settings on the Shift windows alone.
"""
import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from paired import load  # noqa: E402


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    per_window, stream, window, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    with open(stream, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        parcels = list(reader)
    _, shift = load([per_window])
    starts = sorted(w for w, s in shift.items() if s)
    if not starts:
        sys.exit(f"{per_window}: no window is marked shift")
    id_col = header.index("id") if "id" in header else None
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        n = 0
        for s in starts:
            if s + window > len(parcels):
                sys.exit(f"{per_window}: window {s} runs past the end of {stream}")
            for p in parcels[s : s + window]:
                p = list(p)
                if id_col is not None:
                    p[id_col] = str(n)
                w.writerow(p)
                n += 1
    print(f"{out}: {len(starts)} windows, {n} parcels", file=sys.stderr)


if __name__ == "__main__":
    main()
