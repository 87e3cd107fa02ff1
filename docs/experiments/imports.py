#!/usr/bin/env python3
"""The import graph of packline's library, and any circle in it.

    python3 docs/experiments/imports.py [--room policy] [--dot]

Reads every `use` (and `pub use`) of src/ outside test modules, and every path written in the
code itself (`crate::eval::quantile(..)`, a field's `super::overview::Overview`), comments left
out; resolves `crate::`, `super::` and `self::` paths to the module they name, and draws one edge
per (module, imported module):
between the top-level rooms (packing, data, policy, planner, eval, line, record, serve,
console, cli), or, with `--room R`, between the modules inside room R. It prints the edges and
every strongly connected component of more than one node (a circle), and exits 1 if there is
one. Standard library only.
"""
import argparse
import re
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"


def module_of(path):
    """`src/policy/train/mod.rs` -> ['policy', 'train']; `src/lib.rs` -> []."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return parts


def without_tests(text):
    """The text before `#[cfg(test)] mod tests` (test modules may import anything)."""
    m = re.search(r"#\[cfg\(test\)\]\s*mod\s+\w+\s*\{", text)
    return text[: m.start()] if m else text


def uses(text):
    """The paths of every `use` statement, braces expanded one level."""
    out = []
    for m in re.finditer(r"^\s*(?:pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", text, re.M):
        path = re.sub(r"\s+", "", m.group(1))
        if "{" in path:
            head, rest = path.split("{", 1)
            for item in rest.rstrip("}").split(","):
                if item:
                    out.append(head + item.split("{")[0])
        else:
            out.append(path)
    return out


def without_comments(text):
    """The text with `//` comments (doc comments too) and string literals blanked."""
    text = re.sub(r'"(?:[^"\\\n]|\\.)*"', '""', text)
    return re.sub(r"//[^\n]*", "", text)


def paths(text):
    """Every `crate::…`, `super::…`, `self::…` and `packline::…` path written outside `use`
    statements."""
    code = re.sub(r"^\s*(?:pub(?:\([^)]*\))?\s+)?use\s+[^;]+;", "", text, flags=re.M)
    return [
        m.group(0)
        for m in re.finditer(r"\b(?:crate|super|self|packline)(?:::\w+)+", code)
    ]


def resolve(module, path, is_dir_module):
    """The module path `path` (as written in `module`) names, or None if outside the crate."""
    segs = path.split("::")
    if segs[0] == "crate":
        base, segs = [], segs[1:]
    elif segs[0] in ("super", "self"):
        # A file module's `super` is its parent; a mod.rs module's `self` is itself.
        base = list(module)
        while segs and segs[0] in ("super", "self"):
            if segs[0] == "super":
                base = base[:-1]
            segs = segs[1:]
    elif segs[0] == "packline":
        base, segs = [], segs[1:]
    else:
        return None
    return base + [s for s in segs if s not in ("*", "self")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--room", help="draw the graph inside this top-level module")
    ap.add_argument("--dot", action="store_true", help="print Graphviz dot instead of edges")
    a = ap.parse_args()
    modules = {tuple(module_of(p)): p for p in SRC.rglob("*.rs")}
    # What each module re-exports from its children: {module: {item: child}}.
    reexports = {}
    for mod, path in modules.items():
        text = without_comments(without_tests(path.read_text()))
        for m in re.finditer(r"^\s*pub(?:\([^)]*\))?\s+use\s+(\w+)::([^;]+);", text, re.M):
            child, rest = m.group(1), m.group(2).strip()
            if mod + (child,) not in modules:
                continue
            names = rest.strip("{}").split(",") if rest.startswith("{") else [rest]
            for n in names:
                n = n.split(" as ")[-1].split("::")[-1].strip()
                if n and n != "*":
                    reexports.setdefault(mod, {})[n] = child
    # Modules their parent declares under `#[cfg(test)]` (`mod replay_tests;`) are tests.
    test_only = set()
    for mod, path in modules.items():
        for m in re.finditer(
            r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", path.read_text()
        ):
            test_only.add(mod + (m.group(1),))
    depth = 1 if a.room is None else 2

    def node(m):
        if a.room is None:
            return m[0] if m else None
        if len(m) < 2 or m[0] != a.room:
            return None
        return m[1]

    edges = set()
    for mod, path in modules.items():
        if any(mod[: i + 1] in test_only for i in range(len(mod))):
            continue
        src = node(list(mod))
        if src is None or (a.room is None and src in ("lib", "main")):
            continue
        text = without_comments(without_tests(path.read_text()))
        for u in uses(text) + paths(text):
            target = resolve(list(mod), u, path.name == "mod.rs")
            if target is None:
                continue
            # The longest prefix of the path that is a module; an item a module re-exports
            # from its child (`pub use greedy::Greedy` in planner/mod.rs) is the child's.
            full = target
            while target and tuple(target) not in modules:
                target = target[:-1]
            item = full[len(target)] if len(full) > len(target) else None
            child = reexports.get(tuple(target), {}).get(item)
            if child:
                target = target + [child]
            dst = node(target[:depth] if a.room is None else target)
            if dst and dst != src:
                edges.add((src, dst))
    nodes = sorted({x for e in edges for x in e})
    if a.dot:
        print("digraph imports {")
        for s, d in sorted(edges):
            print(f'  "{s}" -> "{d}";')
        print("}")
    else:
        for s in nodes:
            print(f"{s:10} -> {', '.join(sorted(d for (x, d) in edges if x == s)) or '-'}")
    # Tarjan's strongly connected components.
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for (x, w) in edges:
            if x != v:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(comp)

    sys.setrecursionlimit(10000)
    for v in nodes:
        if v not in index:
            visit(v)
    circles = [sorted(c) for c in comps if len(c) > 1]
    where = f"inside {a.room}" if a.room else "between the rooms"
    if circles:
        print(f"circles {where}: {circles}")
        sys.exit(1)
    print(f"no circle {where} ({len(nodes)} modules, {len(edges)} edges)")


if __name__ == "__main__":
    main()
