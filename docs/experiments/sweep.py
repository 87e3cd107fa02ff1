#!/usr/bin/env python3
"""Runs `packline eval` once per setting of a grid and prints one Markdown row per run.

usage: sweep.py PACKLINE OUT.md -- EVAL-ARGS... --grid NAME=V1,V2 [--grid NAME=...]

Each grid entry is an eval flag (`c-puct`, `q-norm`, `fpu`, `lambda`, `alpha`, `batch`,
`lookahead`, `trials`, `budget-ms`, `methods`, ...); every combination is run with the common
EVAL-ARGS. Rows give overall and Shift utilization, items and the median decision time of every
method. The JSON of each run is kept beside OUT.md (OUT.d/RUN.json), so the table can be rebuilt.
Python 3 standard library only.
"""
import itertools
import json
import os
import subprocess
import sys


def main():
    args = sys.argv[1:]
    if len(args) < 3 or "--" not in args:
        sys.exit(__doc__)
    packline, out = args[0], args[1]
    rest = args[args.index("--") + 1:]
    grid = []
    common = []
    i = 0
    while i < len(rest):
        if rest[i] == "--grid":
            name, values = rest[i + 1].split("=", 1)
            grid.append((name, values.split(",")))
            i += 2
        else:
            common.append(rest[i])
            i += 1
    runs_dir = out + ".d"
    os.makedirs(runs_dir, exist_ok=True)
    names = [g[0] for g in grid]
    rows = []
    header = "| " + " | ".join(names) + " | method | util | items | S.util | S.items | ms med | trials |"
    rule = "|" + "---|" * (len(names) + 7)
    with open(out, "w") as f:
        f.write("`%s eval %s`\n\n" % (os.path.basename(packline), " ".join(common)))
        f.write(header + "\n" + rule + "\n")
        for combo in itertools.product(*[g[1] for g in grid]):
            tag = "_".join("%s=%s" % (n, v) for n, v in zip(names, combo)) or "run"
            path = os.path.join(runs_dir, tag.replace("/", "-") + ".json")
            cmd = [packline, "eval"] + common + ["--json", path]
            for n, v in zip(names, combo):
                cmd += ["--" + n, v]
            if not os.path.exists(path):
                r = subprocess.run(cmd, capture_output=True, text=True)
                if r.returncode != 0:
                    print("failed:", " ".join(cmd), r.stderr[-2000:], file=sys.stderr)
                    continue
            rep = json.load(open(path))
            for m in rep["methods"]:
                row = "| " + " | ".join(combo) + " | %s | %.4f | %.2f | %.4f | %.2f | %.3f | %.1f |" % (
                    m["name"], m["overall"]["utilization"], m["overall"]["items"],
                    m["shift"]["utilization"], m["shift"]["items"],
                    m["ms_per_decision"]["median"], m.get("trials_per_decision", 0.0))
                f.write(row + "\n")
                f.flush()
                print(row, flush=True)


if __name__ == "__main__":
    main()
