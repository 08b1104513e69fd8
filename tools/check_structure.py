#!/usr/bin/env python3
"""The structure checks of CI (docs/ARCHITECTURE.md, "sam-algos, module by module").

Usage: python3 tools/check_structure.py [--print] [REPO]

1. No import circle between the files of any crate of the workspace. A file imports another when
   its non-test code names a path `crate::a::b`, `super::x` or `self::x` that resolves to that
   file (the longest prefix that is a module file; grouped `use` paths are expanded, comments and
   `#[cfg(test)] mod ... { }` blocks are skipped).
2. In sam-algos, the building blocks never import the run layer or a learner.
3. The module table of docs/ARCHITECTURE.md names, for every top-level module of sam-algos, exactly
   the modules its files import (the "uses" column: names in backticks; text in parentheses is a
   remark and not read).

`--print` prints each module's dependencies as the code has them. Exit status 1 on any failure.
"""
import os
import re
import sys

# sam-algos' layers: a building block imports building blocks only.
BUILDING_BLOCKS = {
    "nn", "optim", "normalize", "absorbing", "noise", "parallel", "adversarial", "records",
    "files", "error", "msgpack_check", "config",
}
RUN_AND_LEARNERS = {"run", "sam", "gail", "bc", "td3", "fuzz", "instantiate"}
# Modules the table leaves out: the crate's error type and the private helpers every module uses.
NOT_IN_TABLE = {"error", "msgpack_check", "instantiate"}


def strip(src):
    """Source without `#[cfg(test)] mod` blocks, comments and string literals."""
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+\w+\s*\{", src):
        if m.start() < i:
            continue
        out.append(src[i:m.start()])
        depth, j = 1, m.end()
        while j < len(src) and depth:
            depth += {"{": 1, "}": -1}.get(src[j], 0)
            j += 1
        i = j
    out.append(src[i:])
    src = "".join(out)
    src = re.sub(r"//[^\n]*", "", src)
    src = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    return re.sub(r'"(\\.|[^"\\])*"', '""', src)


def expand(path):
    """'crate::{a, b::{c, d}}' -> ['crate::a', 'crate::b::c', 'crate::b::d']"""
    m = re.match(r"^(.*?)\{(.*)\}$", path.strip())
    if not m:
        return [path.strip()]
    head, body = m.group(1), m.group(2)
    parts, depth, cur = [], 0, ""
    for ch in body:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += {"{": 1, "}": -1}.get(ch, 0)
        cur += ch
    parts.append(cur)
    return [p for x in parts if x.strip() for p in expand(head + x.strip())]


def module_files(src_dir):
    mods = {}
    for root, _, files in os.walk(src_dir):
        for f in files:
            if f.endswith(".rs"):
                rel = os.path.relpath(os.path.join(root, f), src_dir)[:-3].split(os.sep)
                if rel[-1] in ("mod", "lib", "main"):
                    rel = rel[:-1]
                mods[tuple(rel)] = os.path.join(root, f)
    return mods


def crate_edges(src_dir):
    """{file: {imported file}} and {file: module path}."""
    mods = module_files(src_dir)
    edges = {f: set() for f in mods.values()}
    for mod, f in mods.items():
        src = strip(open(f, encoding="utf-8", errors="replace").read())
        paths = []
        for m in re.finditer(r"\buse\s+((?:crate|super|self)::[^;]+);", src, re.S):
            paths += expand(re.sub(r"\s+", "", m.group(1)))
        paths += re.findall(r"\b((?:crate|super)(?:::\w+)+)", src)
        for p in paths:
            segs = p.split("::")
            if segs[0] == "crate":
                base, rest = (), segs[1:]
            else:
                base, i = list(mod), 0
                while i < len(segs) and segs[i] in ("super", "self"):
                    if segs[i] == "super":
                        base = base[:-1]
                    i += 1
                base, rest = tuple(base), segs[i:]
            for k in range(len(rest), -1, -1):
                cand = base + tuple(rest[:k])
                if cand in mods:
                    if mods[cand] != f:
                        edges[f].add(mods[cand])
                    break
    return edges, {f: m for m, f in mods.items()}


def circles(edges):
    """Strongly connected components of more than one file (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    advanced = True
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def module_uses(edges, modpath):
    """{top-level module: {top-level modules its files import}} (the crate root left out)."""
    uses = {}
    for f, targets in edges.items():
        m = modpath[f]
        if not m:
            continue
        top = m[0]
        uses.setdefault(top, set())
        for t in targets:
            tm = modpath[t]
            if tm and tm[0] != top:
                uses[top].add(tm[0])
    return uses


def table_uses(arch_text):
    """{module: {modules}} from ARCHITECTURE.md's sam-algos module table."""
    section = arch_text.split("## sam-algos, module by module", 1)
    if len(section) < 2:
        return None
    rows = {}
    for line in section[1].split("\n## ", 1)[0].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", cells[0]))
        uses = set(re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", cells[-1])))
        for n in names:
            rows[n] = uses
    return rows


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    show = "--print" in sys.argv
    repo = args[0] if args else "."
    failures = []
    for root, dirs, files in os.walk(repo):
        dirs[:] = sorted(d for d in dirs if d not in ("target", ".git", "fuzz", "templates", "third_party"))
        if "Cargo.toml" in files and os.path.isdir(os.path.join(root, "src")):
            edges, modpath = crate_edges(os.path.join(root, "src"))
            for comp in circles(edges):
                failures.append("import circle: " + " <-> ".join(os.path.relpath(c, repo) for c in comp))
    algos = os.path.join(repo, "sam-algos", "src")
    edges, modpath = crate_edges(algos)
    uses = module_uses(edges, modpath)
    for m in sorted(uses):
        if m in BUILDING_BLOCKS and uses[m] & RUN_AND_LEARNERS:
            failures.append(
                f"sam-algos: the building block `{m}` imports "
                + ", ".join(f"`{x}`" for x in sorted(uses[m] & RUN_AND_LEARNERS))
                + " (building blocks never import the run layer or a learner)"
            )
        if show:
            print(f"{m}: " + (", ".join(f"`{x}`" for x in sorted(uses[m] - NOT_IN_TABLE)) or "—"))
    arch = os.path.join(repo, "docs", "ARCHITECTURE.md")
    table = table_uses(open(arch, encoding="utf-8").read()) if os.path.exists(arch) else None
    if table is None:
        failures.append("docs/ARCHITECTURE.md has no \"sam-algos, module by module\" table")
    else:
        for m in sorted(set(uses) - NOT_IN_TABLE):
            code = uses[m] - NOT_IN_TABLE
            if m not in table:
                failures.append(f"docs/ARCHITECTURE.md: module `{m}` is not in the module table")
            elif table[m] != code:
                failures.append(
                    f"docs/ARCHITECTURE.md: `{m}` uses "
                    + (", ".join(f"`{x}`" for x in sorted(code)) or "nothing")
                    + " in the code, the table says "
                    + (", ".join(f"`{x}`" for x in sorted(table[m])) or "nothing")
                )
        for m in sorted(set(table) - set(uses)):
            failures.append(f"docs/ARCHITECTURE.md: the module table names `{m}`, which is not a module of sam-algos")
    for f in failures:
        print(f)
    print(f"check_structure: {len(failures)} problem(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
