#!/usr/bin/env python3
"""Runs `packline eval` in the Virtual and the Realistic setting and prints the paper's table
layout in Markdown: per method, Overall and Shift utilization and items, and the median decision
time, for each setting.

usage: table.py PACKLINE OUT.md [--settings virtual,realistic] [--realistic-args "..."] -- EVAL-ARGS...

EVAL-ARGS are passed to every run (stream, bin, model, methods, windows...). --realistic-args
adds flags to the Realistic runs only (e.g. a gripper scaled to a small bin). Each run's JSON is
kept beside OUT.md (OUT.d/SETTING.json) and reused if present, so a table can be rebuilt without
re-running. Python 3 standard library only.
"""
import json
import os
import shlex
import subprocess
import sys


def main():
    args = sys.argv[1:]
    if len(args) < 3 or "--" not in args:
        sys.exit(__doc__)
    packline, out = args[0], args[1]
    opts = args[2:args.index("--")]
    common = args[args.index("--") + 1:]
    settings = ["virtual", "realistic"]
    extra = {"virtual": [], "realistic": []}
    i = 0
    while i < len(opts):
        if opts[i] == "--settings":
            settings = opts[i + 1].split(",")
        elif opts[i] == "--realistic-args":
            extra["realistic"] = shlex.split(opts[i + 1])
        i += 2
    runs = out + ".d"
    os.makedirs(runs, exist_ok=True)
    reports = {}
    for s in settings:
        path = os.path.join(runs, s + ".json")
        cmd = [packline, "eval"] + common + ["--setting", s] + extra[s] + ["--json", path]
        if not os.path.exists(path):
            print(" ".join(shlex.quote(c) for c in cmd), file=sys.stderr, flush=True)
            r = subprocess.run(cmd, capture_output=True, text=True)
            sys.stderr.write(r.stdout)
            if r.returncode != 0:
                sys.exit("failed: %s\n%s" % (" ".join(cmd), r.stderr[-3000:]))
        reports[s] = json.load(open(path))
    with open(out, "w") as f:
        first = reports[settings[0]]
        f.write("`packline eval %s` with `--setting %s`%s\n\n" % (
            " ".join(common), "|".join(settings),
            (" (Realistic adds `%s`)" % " ".join(extra["realistic"])) if extra["realistic"] else ""))
        f.write("%d windows, %d in Shift; Shift by %s.\n\n" % (
            first["windows"], first["shift_windows"], first.get("shift_table", "?")))
        head = "| method |"
        rule = "|---|"
        for s in settings:
            S = s.capitalize()
            head += " %s util | items | Shift util | Shift items | ms (median) |" % S
            rule += "---:|---:|---:|---:|---:|"
        f.write(head + "\n" + rule + "\n")
        names = [m["name"] for m in first["methods"]]
        for n in names:
            row = "| %s |" % n
            for s in settings:
                m = next(x for x in reports[s]["methods"] if x["name"] == n)
                row += " %.4f | %.2f | %.4f | %.2f | %.2f |" % (
                    m["overall"]["utilization"], m["overall"]["items"],
                    m["shift"]["utilization"], m["shift"]["items"],
                    m["ms_per_decision"]["median"])
            f.write(row + "\n")
        if "policy" in names:
            f.write("\nRelative to `policy` (utilization):\n\n")
            for s in settings:
                ms = {x["name"]: x for x in reports[s]["methods"]}
                base = ms["policy"]
                gains = []
                for n in names:
                    if n == "policy":
                        continue
                    o = ms[n]["overall"]["utilization"] / base["overall"]["utilization"] - 1
                    sh = ms[n]["shift"]["utilization"] / base["shift"]["utilization"] - 1
                    gains.append("`%s` %+.1f%% overall, %+.1f%% Shift" % (n, 100 * o, 100 * sh))
                f.write("- %s: %s\n" % (s.capitalize(), "; ".join(gains)))
    print(open(out).read())


if __name__ == "__main__":
    main()
