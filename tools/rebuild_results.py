#!/usr/bin/env python3
"""Rebuild docs/results/summary.{csv,md}, the figures and RESULTS.md's grid table from the manifest.

    python3 tools/rebuild_results.py              # write docs/results/ and docs/RESULTS.md's table
    python3 tools/rebuild_results.py --check      # rebuild into a temporary folder, compare, write nothing
    python3 tools/rebuild_results.py --no-figures # the tables only

`docs/results/manifest.toml` names every published row and exactly the kept records it is made
of (`[[row]]` with `env`, `name`, `source`, `records`), or says that it has none (`records = []`,
`why`, and the row as it was summarised, `csv` and `md`). No globs: a new record enters a row
only by being named here.

For each row with records, the records are linked into a temporary run tree
(`<algo>/<env>-s<seed>`) and the benchmark runner summarises them (`--summary-only`: it starts
no run); the runner's row `source` (`sam`, `sam-avg`, `gail-trpo`, `gail-ppo`, `bc`) becomes the
published row `name`. Figures: `all-tasks.png` and `<task>.png` of the rows without a label,
and for each label (`label = "td3bc"` on a row) `all-tasks-<label>.png` and `<task>-<label>.png`
of that label's SAM rows beside the unlabelled rows of the other algorithms.

The runner is `cargo run --release --example benchmark --` unless BENCHMARK names a built binary
(CI: `BENCHMARK=target/debug/examples/benchmark`, the one the test command built). Run from the
repository root. Files are written to a temporary name and renamed.
"""
import argparse
import csv
import filecmp
import io
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import tomllib

MANIFEST = "docs/results/manifest.toml"
RUNS = "docs/results/runs"
OUT = "docs/results"
RESULTS = "docs/RESULTS.md"
HEAD = "| task | algorithm |"
ENVS = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Reacher-v5", "Hopper-v5", "Walker2d-v5"]
SOURCES = {"sam": "sam", "sam-avg": "sam", "gail-trpo": "gail-trpo", "gail-ppo": "gail-ppo", "bc": "bc"}
NOTE = (
    "Produced by `python3 tools/rebuild_results.py` from `docs/results/manifest.toml` (working "
    "directory: the repository root): each row is the benchmark runner's `--summary-only` over "
    "exactly the kept records the manifest names for it, or, where it says `none`, the row as it "
    "was summarised before records were kept. Scores are normalised: (R - R_random) / "
    "(R_expert - R_random)."
)


def fail(msg):
    sys.exit(f"rebuild_results: {msg}")


def runner():
    cmd = os.environ.get("BENCHMARK")
    return shlex.split(cmd) if cmd else ["cargo", "run", "--quiet", "--release", "--example", "benchmark", "--"]


def record_info(rec):
    """(seed, interactions) of a kept record, from its run.json."""
    path = os.path.join(RUNS, rec, "run.json")
    try:
        with open(path) as f:
            info = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{path}: {e} (the manifest names a record that is not a complete kept run)")
    return info["seed"], info["interactions"], info["env"], info["algorithm"]


def link_tree(tree, records, env, folder):
    """Link `records` into tree/<folder>/<env>-s<seed>; return (first seed, seeds, budget)."""
    seeds, budgets = [], set()
    os.makedirs(os.path.join(tree, folder), exist_ok=True)
    for rec in records:
        seed, interactions, renv, ralgo = record_info(rec)
        if renv != env:
            fail(f"{rec} is a run of {renv}, named in a row of {env}")
        if ralgo != folder:
            fail(f"{rec} is a {ralgo} run, named in a row of {folder}")
        dst = os.path.join(tree, folder, f"{env}-s{seed}")
        if os.path.lexists(dst):
            fail(f"two records of {env} seed {seed} in one row ({rec})")
        os.symlink(os.path.abspath(os.path.join(RUNS, rec)), dst)
        seeds.append(seed)
        budgets.add(interactions)
    seeds.sort()
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        fail(f"a row's seeds must be consecutive (the runner takes --first-seed and --seeds): {seeds}")
    return seeds[0], len(seeds), max(budgets)


def summarise(tree, envs, folders, first, n, budget, log):
    """The runner's --summary-only over `tree`; returns (csv rows by (env, algo), md rows by the same)."""
    algo_is_gail = any(f.startswith("gail") for f in folders)
    cmd = runner() + [
        "--envs", ",".join(envs), "--algos", ",".join(folders), "--seeds", str(n),
        "--first-seed", str(first), "--summary-only", "--out", tree,
    ]
    cmd += ["--gail-interactions", str(budget)] if algo_is_gail else ["--interactions", str(budget)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    log.write(done.stdout + done.stderr)
    if done.returncode != 0:
        fail(f"{' '.join(cmd)} failed:\n{done.stdout}{done.stderr}")
    with open(os.path.join(tree, "summary.csv"), newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    by = {(r[0], r[1]): r for r in rows[1:] if r}
    md = {}
    with open(os.path.join(tree, "summary.md")) as f:
        for line in f:
            if line.startswith("| ") and not line.startswith(HEAD) and not line.startswith("| ---"):
                cells = [c.strip() for c in line.strip().strip("|").split("|")]
                md[(cells[0], cells[1])] = line.rstrip("\n")
    return header, by, md


def rename_md(line, name, records):
    cells = line.strip().strip("|").split("|")
    cells[1] = f" {name} "
    return "|" + "|".join(cells) + f"| {records} |"


def order(row):
    rank = ["sam", "sam-avg", "gail-trpo", "gail-ppo", "bc"]
    name = row["name"]
    r = rank.index(name) if name in rank else 1.5 if name.startswith("sam-") else len(rank)
    return (ENVS.index(row["env"]) if row["env"] in ENVS else len(ENVS), r, name)


def load_manifest():
    with open(MANIFEST, "rb") as f:
        man = tomllib.load(f)
    rows = man.get("row", [])
    seen = set()
    for r in rows:
        for key in ("env", "name", "records"):
            if key not in r:
                fail(f"{MANIFEST}: a row without `{key}`: {r}")
        if (r["env"], r["name"]) in seen:
            fail(f"{MANIFEST}: two rows {r['env']} {r['name']}")
        seen.add((r["env"], r["name"]))
        if r["records"]:
            if r.get("source") not in SOURCES:
                fail(f"{MANIFEST}: {r['env']} {r['name']}: `source` must be one of {sorted(SOURCES)}")
        elif not all(k in r for k in ("why", "csv", "md")):
            fail(f"{MANIFEST}: {r['env']} {r['name']} has no records, so it needs `why`, `csv` and `md`")
    return rows


def rebuild(out, figures, log):
    rows = load_manifest()
    work = tempfile.mkdtemp(prefix="rebuild-results-")
    try:
        header = None
        csv_rows, md_rows = {}, {}
        cache = {}
        for i, r in enumerate(rows):
            key = (r["env"], r["name"])
            if not r["records"]:
                csv_rows[key] = next(csv.reader([r["csv"]])) + [f"none: {r['why']}"]
                md_rows[key] = r["md"].rstrip() + f" none: {r['why']} |"
                continue
            folder = SOURCES[r["source"]]
            ck = (r["env"], folder, tuple(sorted(r["records"])))
            if ck not in cache:
                tree = os.path.join(work, f"row{i}")
                first, n, budget = link_tree(tree, r["records"], r["env"], folder)
                cache[ck] = summarise(tree, [r["env"]], [folder], first, n, budget, log)
            header, by, md = cache[ck]
            src = (r["env"], r["source"])
            if src not in by:
                fail(f"the runner gave no row {src} for {key} (a `sam-avg` row needs records with eval_online.csv)")
            n_rec = len(r["records"])
            csv_rows[key] = by[src][:1] + [r["name"]] + by[src][2:] + [f"kept: {n_rec}"]
            md_rows[key] = rename_md(md[src], r["name"], f"{n_rec} kept")
        if header is None:
            fail("no row of the manifest has records")
        ordered = sorted(rows, key=order)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header + ["records"])
        for r in ordered:
            w.writerow(csv_rows[(r["env"], r["name"])])
        md_head = (
            "| task | algorithm | seeds | reached 0.9 | interactions to 0.9 (median; per seed) | "
            "last-ten score (mean; per seed) | best score per seed | final return (mean +- sd) | "
            "expert / random | wall time per run | records |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
        )
        md = NOTE + "\n\n" + md_head + "\n".join(md_rows[(r["env"], r["name"])] for r in ordered) + "\n"
        write(os.path.join(out, "summary.csv"), buf.getvalue())
        write(os.path.join(out, "summary.md"), md)
        if figures:
            draw(rows, work, os.path.join(out, "figures"), log)
        return md
    finally:
        shutil.rmtree(work, ignore_errors=True)


def draw(rows, work, figdir, log):
    """The grid's figures and each label's, from the rows' records."""
    os.makedirs(figdir, exist_ok=True)
    plain = [r for r in rows if r["records"] and not r.get("label")]
    labels = sorted({r["label"] for r in rows if r["records"] and r.get("label")})
    for label in [None] + labels:
        tree = os.path.join(work, f"fig-{label or 'grid'}")
        if label is None:
            chosen = plain
        else:
            mine = [r for r in rows if r["records"] and r.get("label") == label]
            chosen = mine + [r for r in plain if SOURCES[r["source"]] != "sam"]
        linked = set()
        envs, folders, seeds, budgets = [], [], set(), {}
        for r in chosen:
            folder = SOURCES[r["source"]]
            for rec in r["records"]:
                seed, interactions, env, _ = record_info(rec)
                dst = os.path.join(tree, folder, f"{env}-s{seed}")
                if dst in linked:
                    continue
                linked.add(dst)
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                os.symlink(os.path.abspath(os.path.join(RUNS, rec)), dst)
                seeds.add(seed)
                budgets[folder] = max(budgets.get(folder, 0), interactions)
                if env not in envs:
                    envs.append(env)
                if folder not in folders:
                    folders.append(folder)
        envs.sort(key=ENVS.index)
        folders.sort(key=["sam", "gail-trpo", "gail-ppo", "bc"].index)
        cmd = runner() + [
            "--envs", ",".join(envs), "--algos", ",".join(folders),
            "--first-seed", str(min(seeds)), "--seeds", str(max(seeds) - min(seeds) + 1),
            "--summary-only", "--out", tree,
        ]
        done = subprocess.run(cmd, capture_output=True, text=True)
        log.write(done.stdout + done.stderr)
        if done.returncode != 0:
            fail(f"{' '.join(cmd)} failed:\n{done.stdout}{done.stderr}")
        label_envs = {r["env"] for r in chosen if label and SOURCES[r["source"]] == "sam"}
        for png in sorted(os.listdir(os.path.join(tree, "figures"))):
            if not png.endswith(".png"):
                continue
            stem = png[:-4]
            if label is None:
                name = png
            elif stem == "all-tasks" or stem in label_envs:
                name = f"{stem}-{label}.png"
            else:
                continue
            shutil.copyfile(os.path.join(tree, "figures", png), os.path.join(figdir, name + ".tmp"))
            os.replace(os.path.join(figdir, name + ".tmp"), os.path.join(figdir, name))


def write(path, text):
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


def sync_results(md, results=RESULTS, check=False):
    """Replace RESULTS.md's grid table (the first table starting with HEAD) by summary.md's."""
    with open(results) as f:
        res = f.read()
    si = md.find(HEAD)
    sj = md.find("\n\n", si)
    table = md[si:] if sj < 0 else md[si:sj]
    table = table.rstrip("\n")
    ri = res.find(HEAD)
    if ri < 0:
        fail(f"{results}: no table starting with '{HEAD}'")
    rj = res.find("\n\n", ri)
    rj = len(res.rstrip("\n")) if rj < 0 else rj
    new = res[:ri] + table + res[rj:]
    if check:
        return new == res
    if new != res:
        write(results, new)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="rebuild into a temporary folder and compare with the committed files")
    ap.add_argument("--no-figures", action="store_true", help="rebuild the tables only")
    args = ap.parse_args()
    log = io.StringIO()
    if args.check:
        tmp = tempfile.mkdtemp(prefix="rebuild-check-")
        try:
            md = rebuild(tmp, figures=False, log=log)
            bad = [n for n in ("summary.csv", "summary.md") if not filecmp.cmp(os.path.join(tmp, n), os.path.join(OUT, n), shallow=False)]
            if not sync_results(md, check=True):
                bad.append("docs/RESULTS.md's grid table")
            for n in bad[:2]:
                if n.startswith("summary"):
                    subprocess.run(["diff", os.path.join(OUT, n), os.path.join(tmp, n)])
            if bad:
                fail(f"the summary rebuilt from {MANIFEST} differs from the committed one in: {', '.join(bad)} "
                     "(run `python3 tools/rebuild_results.py` and commit the result)")
            print(f"rebuild_results: summary.csv, summary.md and RESULTS.md's table equal the rebuild from {MANIFEST}")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return
    md = rebuild(OUT, figures=not args.no_figures, log=log)
    sync_results(md)
    print(f"rebuild_results: wrote {OUT}/summary.csv, summary.md{'' if args.no_figures else ', figures/'} and RESULTS.md's table")


if __name__ == "__main__":
    main()
