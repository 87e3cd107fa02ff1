#!/usr/bin/env python3
"""How often eval's paired interval holds the true gain, measured both ways.

    python3 docs/experiments/coverage.py [--seeds 1000] [--boot-seeds 300] [--svg docs/coverage.svg]

Streams are simulated so the truth is known: each parcel adds noise to every window that holds
it, so window i's utilization is a moving average of `w` parcels' noise, for the reference and
for the method, and the method gains 0.02 on a reference of 0.5 (a true relative gain of 4%).
Windows run at stride 1 and blocks are a window long, as in eval. Two noise models: "even"
(uniform noise) and "early ends" (one parcel in twelve ends its windows' bins early, a drop
of 0.15, the lumpy case eval meets). For 13, 25, 60 and 150 blocks it prints the coverage of
the t interval eval gives now (intervals.t_interval) and of the block bootstrap it replaced
(intervals.bootstrap, 500 resamples), and writes the figure. Standard library only.
"""
import argparse
import random

import intervals

W = 20
TRUE = 0.04


def stream(rng, windows, lumpy):
    def noise():
        out = []
        for _ in range(windows + W):
            x = rng.uniform(-0.3, 0.3)
            if lumpy and rng.random() < 1 / 12:
                x -= 0.15 * W
            out.append(x)
        # Centre the drop so both methods keep their expected means (0.5 and 0.52).
        mean = -0.15 * W / 12 if lumpy else 0.0
        pre = [0.0]
        for x in out:
            pre.append(pre[-1] + x - mean)
        return [(pre[i + W] - pre[i]) / W for i in range(windows)]

    e, f = noise(), noise()
    r = [0.5 + x for x in e]
    m = [a + 0.02 + x for a, x in zip(r, f)]
    return m, r


def coverage(k, seeds, boot_seeds, lumpy):
    windows = k * W
    blocks = [i // W for i in range(windows)]
    t_hits = b_hits = 0
    for seed in range(seeds):
        rng = random.Random(seed * 7919 + k + 100000 * lumpy)
        m, r = stream(rng, windows, lumpy)
        _, lo, hi, _ = intervals.t_interval(m, r, blocks)
        t_hits += lo <= TRUE <= hi
        if seed < boot_seeds:
            _, lo, hi, _ = intervals.bootstrap(m, r, blocks, random.Random(seed), 500)
            b_hits += lo <= TRUE <= hi
    return t_hits / seeds, b_hits / max(boot_seeds, 1)


def svg(rows, path):
    width, height, left, bottom = 560, 320, 60, 40
    xs = sorted({k for k, *_ in rows})
    lo_y, hi_y = 0.70, 1.0

    def px(k):
        return left + (xs.index(k) + 0.5) * (width - left - 20) / len(xs)

    def py(c):
        return 20 + (hi_y - min(max(c, lo_y), hi_y)) / (hi_y - lo_y) * (height - bottom - 20)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    for c in (0.70, 0.75, 0.80, 0.85, 0.90, 0.95, 1.0):
        dash = '' if c == 0.95 else ' stroke-dasharray="2,3"'
        out.append(f'<line x1="{left}" x2="{width - 20}" y1="{py(c):.1f}" y2="{py(c):.1f}" stroke="#999"{dash}/>')
        out.append(f'<text x="{left - 6}" y="{py(c) + 4:.1f}" text-anchor="end">{c:.0%}</text>')
    for k in xs:
        out.append(f'<text x="{px(k):.1f}" y="{height - bottom + 16}" text-anchor="middle">{k}</text>')
    out.append(f'<text x="{(left + width) / 2:.0f}" y="{height - 6}" text-anchor="middle">blocks of windows</text>')
    series = [("t interval (now), even", 2, False, "#1f77b4", ""), ("t interval (now), early ends", 2, True, "#1f77b4", ' stroke-dasharray="6,3"'),
              ("block bootstrap (before), even", 3, False, "#d62728", ""), ("block bootstrap (before), early ends", 3, True, "#d62728", ' stroke-dasharray="6,3"')]
    for i, (label, col, lumpy, colour, dash) in enumerate(series):
        pts = [(px(row[0]), py(row[col])) for row in rows if row[1] == lumpy]
        path_d = " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)
        out.append(f'<polyline points="{path_d}" fill="none" stroke="{colour}" stroke-width="2"{dash}/>')
        for x, y in pts:
            out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{colour}"/>')
        out.append(f'<line x1="{left + 10}" x2="{left + 40}" y1="{height - bottom - 70 + 14 * i}" y2="{height - bottom - 70 + 14 * i}" stroke="{colour}" stroke-width="2"{dash}/>')
        out.append(f'<text x="{left + 46}" y="{height - bottom - 66 + 14 * i}">{label}</text>')
    out.append(f'<text x="{left}" y="14">Coverage of the true gain at a nominal 95% (coverage.py)</text>')
    out.append('</svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--boot-seeds", type=int, default=300)
    ap.add_argument("--svg", default=None)
    a = ap.parse_args()
    rows = []
    print(f"{'blocks':>6} {'noise':>10} {'t interval':>11} {'bootstrap':>10}   ({a.seeds} / {a.boot_seeds} streams)")
    for lumpy in (False, True):
        for k in (13, 25, 60, 150):
            t, b = coverage(k, a.seeds, a.boot_seeds, lumpy)
            rows.append((k, lumpy, t, b))
            print(f"{k:>6} {'early ends' if lumpy else 'even':>10} {t:>11.3f} {b:>10.3f}", flush=True)
    if a.svg:
        svg(rows, a.svg)


if __name__ == "__main__":
    main()
