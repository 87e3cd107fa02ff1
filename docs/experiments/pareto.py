#!/usr/bin/env python3
"""The Pareto figure of docs/lab/2026-12-24-results.md: utilization against the median decision time, one panel
per set, one series per method, from `pareto.csv` (set, series, n, util, ms; filled from the
`eval` reports that `results.sh plan-end` writes). Writes an SVG with no Python packages:

    python3 docs/experiments/pareto.py docs/experiments/pareto.csv docs/pareto.svg
"""
import csv
import math
import sys
from collections import defaultdict

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#e377c2", "#7f7f7f", "#bcbd22", "#aec7e8"]
W, H, PAD = 360, 270, 48


def panel(name, rows, x0, colour_of):
    """One panel's SVG: log-scaled ms on x, utilization on y."""
    ms = [r["ms"] for r in rows]
    ut = [r["util"] for r in rows]
    lx0, lx1 = math.log10(min(ms)) - 0.1, math.log10(max(ms)) + 0.1
    y0, y1 = min(ut) - 0.005, max(ut) + 0.005

    def px(m):
        return x0 + PAD + (math.log10(m) - lx0) / (lx1 - lx0) * (W - PAD - 10)

    def py(u):
        return H - PAD + 10 - (u - y0) / (y1 - y0) * (H - PAD - 20)

    out = [f'<text x="{x0 + W / 2}" y="14" text-anchor="middle" font-weight="bold">{name}</text>']
    out.append(
        f'<rect x="{x0 + PAD}" y="10" width="{W - PAD - 10}" height="{H - PAD - 0}" '
        'fill="none" stroke="#999"/>'
    )
    for e in range(math.floor(lx0), math.ceil(lx1) + 1):
        for m in (1, 2, 5):
            v = m * 10**e
            if lx0 <= math.log10(v) <= lx1:
                x = px(v)
                out.append(f'<line x1="{x}" y1="{H - PAD + 10}" x2="{x}" y2="{H - PAD + 14}" stroke="#333"/>')
                out.append(f'<text x="{x}" y="{H - PAD + 26}" text-anchor="middle" font-size="10">{v:g}</text>')
    steps = 5
    for k in range(steps + 1):
        u = y0 + (y1 - y0) * k / steps
        y = py(u)
        out.append(f'<line x1="{x0 + PAD - 4}" y1="{y}" x2="{x0 + PAD}" y2="{y}" stroke="#333"/>')
        out.append(f'<text x="{x0 + PAD - 6}" y="{y + 3}" text-anchor="end" font-size="10">{u:.3f}</text>')
    out.append(f'<text x="{x0 + PAD + (W - PAD) / 2}" y="{H - 6}" text-anchor="middle" font-size="11">ms per decision (median, log)</text>')
    series = defaultdict(list)
    for r in rows:
        series[r["series"]].append(r)
    for s, pts in series.items():
        pts.sort(key=lambda r: r["ms"])
        c = colour_of(s)
        if len(pts) > 1:
            path = " ".join(f'{px(r["ms"]):.1f},{py(r["util"]):.1f}' for r in pts)
            out.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="1.5"/>')
        for r in pts:
            out.append(f'<circle cx="{px(r["ms"]):.1f}" cy="{py(r["util"]):.1f}" r="3" fill="{c}"/>')
            if r["n"]:
                out.append(
                    f'<text x="{px(r["ms"]) + 4:.1f}" y="{py(r["util"]) - 4:.1f}" font-size="9" fill="{c}">{r["n"]}</text>'
                )
    return out


def main():
    src, dst = sys.argv[1], sys.argv[2]
    rows = []
    with open(src) as f:
        for r in csv.DictReader(f):
            rows.append({**r, "util": float(r["util"]), "ms": max(float(r["ms"]), 0.01)})
    sets = list(dict.fromkeys(r["set"] for r in rows))
    names = list(dict.fromkeys(r["series"] for r in rows))
    colour_of = lambda s: COLOURS[names.index(s) % len(COLOURS)]
    width = W * len(sets)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{H + 20 + 16 * len(names)}" '
        'font-family="sans-serif" font-size="12">',
        f'<rect width="100%" height="100%" fill="white"/>',
    ]
    for i, s in enumerate(sets):
        out += panel(s, [r for r in rows if r["set"] == s], i * W, colour_of)
        out.append(f'<text x="{i * W + 12}" y="{H / 2}" transform="rotate(-90 {i * W + 12} {H / 2})" text-anchor="middle" font-size="11">utilization</text>')
    for k, s in enumerate(names):
        y = H + 20 + 16 * k
        out.append(f'<circle cx="{PAD + 6}" cy="{y - 4}" r="4" fill="{colour_of(s)}"/>')
        out.append(f'<text x="{PAD + 16}" y="{y}">{s}</text>')
    out.append("</svg>")
    with open(dst, "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
