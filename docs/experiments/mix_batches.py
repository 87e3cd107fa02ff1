#!/usr/bin/env python3
"""Interleaves the batches of two parcel streams: a stream with batches from a warehouse the
model never saw, among the usual ones.

    mix_batches.py HOME.csv FOREIGN.csv EVERY N OUT.csv

Reads both streams (`id,length,width,height,batch` CSV, as `packline gen` writes) and writes
their batches in arrival order, one FOREIGN batch after every EVERY HOME batches, until OUT.csv
holds N parcels or HOME runs out. Ids are renumbered; the batch column is kept, prefixed with
the stream it came from (`home:` or `foreign:`). Deterministic: no random choice.
"""
import csv
import sys


def batches(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out, cur, name = [], [], None
    for r in rows:
        if r["batch"] != name and cur:
            out.append(cur)
            cur = []
        name = r["batch"]
        cur.append(r)
    if cur:
        out.append(cur)
    return out


def main():
    if len(sys.argv) != 6:
        sys.exit(__doc__)
    home, foreign = batches(sys.argv[1]), batches(sys.argv[2])
    every, n, out = int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    seq = []
    fi = 0
    for i, b in enumerate(home):
        seq += [("home", r) for r in b]
        if (i + 1) % every == 0 and fi < len(foreign):
            seq += [("foreign", r) for r in foreign[fi]]
            fi += 1
        if len(seq) >= n:
            break
    seq = seq[:n]
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "length", "width", "height", "batch"])
        for k, (src, r) in enumerate(seq):
            w.writerow([k, r["length"], r["width"], r["height"], f"{src}:{r['batch']}"])
    print(f"{out}: {len(seq)} parcels, {fi} foreign batches", file=sys.stderr)


if __name__ == "__main__":
    main()
