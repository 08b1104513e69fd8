#!/bin/bash
# Summarise issue 15's grid, spread over several benchmark invocations, into docs/results/.
#
#   tools/grid_summary.sh OUT RUN_ROOT...
#
# Each RUN_ROOT is a benchmark `--out` folder (`<algo>/<task>-s<seed>` inside). The complete runs
# of all of them are linked into one temporary folder (a later root's run replaces an earlier
# root's run of the same algorithm, task and seed), the runner summarises them with
# `--summary-only` (no run is started), and summary.csv, summary.md and the PNG figures are
# copied to OUT (e.g. docs/results). Run from the repository root.
#
# Rows are merged into OUT's summary.csv and summary.md: a task x algorithm row of these runs
# replaces the same row there, every other row stays (rows of runs summarised earlier whose
# run directories are gone; `tools/keep_runs.sh` keeps what a summary needs in the repository).
# Per-task figures are replaced for the tasks whose every row now comes from these runs; for a
# task that still has rows of older runs the figure of these runs goes to <task>-kept.png and
# the old figure (of all its algorithms) stays. all-tasks.png likewise (else all-tasks-kept.png).
#
#   tools/grid_summary.sh --label NAME OUT SAM_ROOT... [--with ROOT...]
#
# A SAM preset's own rows beside the grid's: the SAM runs of each SAM_ROOT (their other
# algorithms are ignored) become the rows `sam-NAME` (the online actor) and `sam-NAME-avg` (the
# policy average, with `policy_average`), merged like the others; every other row stays. The
# runs of the other algorithms under each `--with` ROOT (their SAM runs are ignored) are drawn
# beside them in the figures, which go to <task>-NAME.png (tasks with SAM_ROOT runs only) and
# all-tasks-NAME.png; their rows are not touched.
set -euo pipefail
. "$(dirname "$0")/runs_lib.sh"
label=
if [ "${1:-}" = --label ]; then
  label=$2
  shift 2
  case $label in
  '' | *[!a-z0-9-]*)
    echo "--label takes lower-case letters, digits and '-' (it names rows and files), not '$label'" >&2
    exit 2
    ;;
  esac
fi
out=$1
shift
args="$*"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# With --label, the roots before --with give SAM runs only, those after it the other algorithms'.
with=0
for root in "$@"; do
  if [ -n "$label" ] && [ "$root" = --with ]; then
    with=1
    continue
  fi
  for algo_dir in "$root"/*/; do
    algo=$(basename "$algo_dir")
    [ "$algo" = figures ] && continue
    if [ -n "$label" ]; then
      if { [ "$algo" = sam ] && [ "$with" = 1 ]; } || { [ "$algo" != sam ] && [ "$with" = 0 ]; }; then
        continue
      fi
    fi
    mkdir -p "$tmp/$algo"
    for run in "$algo_dir"*/; do
      # Complete runs only (as the runner's check): an unfinished one must not hide a finished one.
      if complete_run "$run"; then
        ln -sfn "$(cd "$run" && pwd)" "$tmp/$algo/$(basename "$run")"
      fi
    done
  done
done
# BENCHMARK: a built benchmark binary to use instead of `cargo run` (e.g. while the tree is
# being edited and a rebuild would cost minutes).
${BENCHMARK:-cargo run --release --example benchmark --} \
  --envs InvertedPendulum-v5,InvertedDoublePendulum-v5,Reacher-v5,Hopper-v5,Walker2d-v5 \
  --algos sam,gail-trpo,gail-ppo,bc --seeds 5 --summary-only --out "$tmp"
mkdir -p "$out/figures"
# The runner names its own command and the temporary folder; name this script's instead.
labelled=${label:+--label $label }
note="Produced by \`tools/grid_summary.sh $labelled$out $args\` (working directory: the repository root) and earlier runs of it: the runner's \`--summary-only\` over the complete runs of those folders, merged into the rows already here. Scores are normalised: (R - R_random) / (R_expert - R_random)."
python3 - "$tmp" "$out" "$note" "$label" <<'PY'
import csv, io, os, sys
tmp, out, note, label = sys.argv[1:5]
envs = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Reacher-v5", "Hopper-v5", "Walker2d-v5"]
algos = ["sam", "sam-avg", "gail-trpo", "gail-ppo", "bc"]
# With a label: this run's SAM rows are renamed, the others are only drawn, not merged.
renamed = {"sam": f"sam-{label}", "sam-avg": f"sam-{label}-avg"} if label else {}
def relabel(rows):
    return {(k[0], renamed[k[1]]): r for k, r in rows.items() if k[1] in renamed} if label else rows
def order(key):
    env, algo = key
    # A labelled preset's rows (sam-NAME, sam-NAME-avg) follow the grid's SAM rows, whichever
    # run of this script wrote them.
    rank = algos.index(algo) if algo in algos else 1.5 if algo.startswith("sam-") else len(algos)
    return (envs.index(env) if env in envs else len(envs), rank, key)
# summary.csv: one row per (env, algorithm).
def read_csv(path):
    if not os.path.isfile(path):
        return None, {}
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], {(r[0], r[1]): r for r in rows[1:] if r and r[2] != "0"}
header, new = read_csv(os.path.join(tmp, "summary.csv"))
new = {k: r[:1] + [k[1]] + r[2:] for k, r in relabel(new).items()}
old_header, old = read_csv(os.path.join(out, "summary.csv"))
if old_header is not None and old_header != header:
    sys.exit(f"{out}/summary.csv has other columns than the runner's: merge by hand")
rows = {**old, **new}
buf = io.StringIO()
w = csv.writer(buf, lineterminator="\n")
w.writerow(header)
for k in sorted(rows, key=order):
    w.writerow(rows[k])
open(os.path.join(out, "summary.csv.tmp"), "w").write(buf.getvalue())
os.replace(os.path.join(out, "summary.csv.tmp"), os.path.join(out, "summary.csv"))
# summary.md: the table's rows, keyed by their first two cells.
def read_md(path):
    if not os.path.isfile(path):
        return [], {}
    lines = open(path).read().splitlines()
    table = [l for l in lines if l.startswith("|")]
    head, body = table[:2], table[2:]
    key = lambda l: tuple(c.strip() for c in l.strip("|").split("|")[:2])
    seeds = lambda l: l.strip("|").split("|")[2].strip()
    return head, {key(l): l for l in body if key(l)[1] and seeds(l) != "0"}
head, new_md = read_md(os.path.join(tmp, "summary.md"))
def rename_cell(line, name):
    cells = line.split("|")
    cells[2] = f" {name} "
    return "|".join(cells)
new_md = {k: rename_cell(l, k[1]) for k, l in relabel(new_md).items()}
_, old_md = read_md(os.path.join(out, "summary.md"))
md = {**old_md, **new_md}
text = note + "\n\n" + "\n".join(head + [md[k] for k in sorted(md, key=order)]) + "\n"
open(os.path.join(out, "summary.md.tmp"), "w").write(text)
os.replace(os.path.join(out, "summary.md.tmp"), os.path.join(out, "summary.md"))
# Tasks whose every row now comes from these runs: only their figures may replace the old ones.
# With a label: the tasks that have its rows, the only ones whose figures are worth copying.
whole = sorted({k[0] for k in new_md} if label else {k[0] for k in md if all(j in new_md for j in md if j[0] == k[0])})
open(os.path.join(tmp, "whole-tasks"), "w").write("\n".join(whole) + "\n")
PY
tasks=0
whole=0
for png in "$tmp"/figures/*.png; do
  name=$(basename "$png")
  [ "$name" = all-tasks.png ] && continue
  if [ -n "$label" ]; then
    # A task without this label's runs would be drawn with the baselines alone: left out.
    if grep -qx "${name%.png}" "$tmp/whole-tasks"; then
      cp "$png" "$out/figures/${name%.png}-$label.png"
      tasks=$((tasks + 1))
    fi
    continue
  fi
  # A task with rows of older runs keeps its figure (of all its algorithms); the figure of
  # these runs alone goes beside it as <task>-kept.png.
  if grep -qx "${name%.png}" "$tmp/whole-tasks"; then
    cp "$png" "$out/figures/"
    whole=$((whole + 1))
  else
    cp "$png" "$out/figures/${name%.png}-kept.png"
  fi
  tasks=$((tasks + 1))
done
# The grid figure likewise: replaced only when every row of all five tasks comes from these
# runs, else the kept runs' grid goes beside it as all-tasks-kept.png.
if [ -f "$tmp/figures/all-tasks.png" ]; then
  if [ -n "$label" ]; then
    cp "$tmp/figures/all-tasks.png" "$out/figures/all-tasks-$label.png"
  elif [ "$whole" -ge 5 ]; then
    cp "$tmp/figures/all-tasks.png" "$out/figures/"
  else
    cp "$tmp/figures/all-tasks.png" "$out/figures/all-tasks-kept.png"
  fi
fi
echo "merged into $out/summary.csv and $out/summary.md; $tasks per-task figures ($whole replacing the old ones) in $out/figures/"
