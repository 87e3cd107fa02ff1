#!/usr/bin/env python3
"""Puts the method rows of one `packline eval --json` report in place of the same methods' rows
in another, run with the same flags (so the same windows and Shift set), and adds any new ones.

usage: splice.py OLD.json NEW.json     (OLD.json is rewritten; NEW.json is removed)

For re-running only the methods a code change touched (REDO=... in table.py and scalability.sh).
Python 3 standard library only.
"""
import json
import os
import sys


def merge(old_path, new_path):
    old, new = json.load(open(old_path)), json.load(open(new_path))
    for k in ("windows", "shift_windows", "bound"):
        if old[k] != new[k]:
            sys.exit("%s: %s differs in the re-run (%s vs %s)" % (old_path, k, old[k], new[k]))
    rows = {m["name"]: m for m in new["methods"]}
    names = [m["name"] for m in old["methods"]]
    old["methods"] = [rows.get(m["name"], m) for m in old["methods"]]
    old["methods"] += [m for m in new["methods"] if m["name"] not in names]
    json.dump(old, open(old_path, "w"), indent=2)
    os.remove(new_path)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    merge(sys.argv[1], sys.argv[2])
