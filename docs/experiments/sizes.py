#!/usr/bin/env python3
"""The largest files and the longest functions of src/, outside test modules.

    python3 docs/experiments/sizes.py [--files 15] [--functions 15] [--rev REV]

A function runs from its `fn` line to the brace that closes its body (braces in strings, chars
and comments skipped); test modules (`#[cfg(test)] mod …`, and files a parent declares under
`#[cfg(test)]`) are left out. `--rev` reads the tree of a git revision instead of the work tree.
Standard library only.
"""
import argparse
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def files(rev):
    if rev:
        out = subprocess.run(["git", "ls-tree", "-r", "--name-only", rev, "src"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
        return {p: subprocess.run(["git", "show", f"{rev}:{p}"], cwd=ROOT, capture_output=True,
                                  text=True, check=True).stdout for p in out if p.endswith(".rs")}
    return {str(p.relative_to(ROOT)): p.read_text() for p in (ROOT / "src").rglob("*.rs")}


def code_only(text):
    """`text` with strings, chars and comments blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i)); i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j])); i = j
        elif c == '"' or text.startswith('r"', i) or text.startswith('r#"', i):
            if c == "r":
                hashes = len(re.match(r"r(#*)\"", text[i:]).group(1))
                end = '"' + "#" * hashes
                j = text.find(end, i + 2 + hashes)
                j = n if j < 0 else j + len(end)
            else:
                j = i + 1
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j])); i = j
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:i + 4] + "  "):
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:])
            j = i + (len(m.group(0)) if m else 1)
            out.append(" " * (j - i)); i = j
        else:
            out.append(c); i += 1
    return "".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, default=15)
    ap.add_argument("--functions", type=int, default=15)
    ap.add_argument("--rev")
    a = ap.parse_args()
    srcs = files(a.rev)
    test_only = set()
    for path, text in srcs.items():
        for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", text):
            d = Path(path).parent if Path(path).name in ("mod.rs", "lib.rs") else Path(path).with_suffix("")
            test_only.add(str(d / f"{m.group(1)}.rs"))
            test_only.add(str(d / m.group(1) / "mod.rs"))
    sizes, fns = [], []
    for path, text in srcs.items():
        if path in test_only:
            continue
        sizes.append((text.count("\n"), path))
        code = code_only(text)
        t = re.search(r"#\[cfg\(test\)\]\s*mod\s+\w+\s*\{", code)
        if t:
            code = code[: t.start()]
        for m in re.finditer(r"\bfn\s+(\w+)[^;{]*\{", code):
            depth, j = 0, m.end() - 1
            while j < len(code):
                if code[j] == "{":
                    depth += 1
                elif code[j] == "}":
                    depth -= 1
                    if depth == 0:
                        break
                j += 1
            first = code.count("\n", 0, m.start()) + 1
            last = code.count("\n", 0, j) + 1
            fns.append((last - first + 1, m.group(1), f"{path}:{first}"))
    print(f"{a.files} largest files (lines):")
    for n, p in sorted(sizes, reverse=True)[: a.files]:
        print(f"  {n:6} {p}")
    print(f"{a.functions} longest functions (lines):")
    for n, name, at in sorted(fns, reverse=True)[: a.functions]:
        print(f"  {n:6} {name:28} {at}")


if __name__ == "__main__":
    main()
