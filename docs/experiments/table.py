#!/usr/bin/env python3
"""Runs `packline eval` in the Virtual and the Realistic setting and prints the paper's table
layout in Markdown: per method, Overall and Shift utilization and items, and the median decision
time, for each setting.

usage: table.py PACKLINE OUT.md [--settings virtual,realistic] [--realistic-args "..."] -- EVAL-ARGS...

EVAL-ARGS are passed to every run (stream, bin, model, methods, windows...). --realistic-args
adds flags to the Realistic runs only (e.g. a gripper scaled to a small bin). Each run's JSON is
kept beside OUT.md (OUT.d/SETTING.json) and reused if present, so a table can be rebuilt without
re-running. With REDO=m1,m2 in the environment, an existing run re-runs only those methods (the
ones a code change touched) and splices their rows in. Python 3 standard library only.
"""
import json
import os
import shlex
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import splice as splice_json  # noqa: E402


def run(cmd):
    print(" ".join(shlex.quote(c) for c in cmd), file=sys.stderr, flush=True)
    r = subprocess.run(cmd, capture_output=True, text=True)
    sys.stderr.write(r.stdout)
    if r.returncode != 0:
        sys.exit("failed: %s\n%s" % (" ".join(cmd), r.stderr[-3000:]))


def splice(path, cmd, redo):
    """Re-runs only the methods in `redo` (those a change to the code touched) with the same
    flags, and puts their rows in place of the old ones in `path`: the windows and the Shift
    set are the same, since they depend on the flags only."""
    i = cmd.index("--methods")
    wanted = [m for m in cmd[i + 1].split(",") if m in redo]
    if not wanted:
        return
    tmp = path + ".redo.json"
    sub = cmd[:i + 1] + [",".join(wanted)] + cmd[i + 2:]
    sub[sub.index("--json") + 1] = tmp
    run(sub)
    splice_json.merge(path, tmp)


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
    # REDO=m1,m2: where a run's JSON exists, re-run only these methods and splice them in.
    redo = [m for m in os.environ.get("REDO", "").split(",") if m]
    runs = out + ".d"
    os.makedirs(runs, exist_ok=True)
    reports = {}
    for s in settings:
        path = os.path.join(runs, s + ".json")
        cmd = [packline, "eval"] + common + ["--setting", s] + extra[s] + ["--json", path]
        if not os.path.exists(path):
            run(cmd)
        elif redo:
            splice(path, cmd, redo)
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
        if "--methods" in common:
            order = common[common.index("--methods") + 1].split(",")
            names = [n for n in order if n in names]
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
