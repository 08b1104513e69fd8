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
set -euo pipefail
out=$1
shift
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for root in "$@"; do
  for algo_dir in "$root"/*/; do
    algo=$(basename "$algo_dir")
    [ "$algo" = figures ] && continue
    mkdir -p "$tmp/$algo"
    for run in "$algo_dir"*/; do
      # Complete runs only (as the runner's check): an unfinished one must not hide a finished one.
      if [ -f "$run/run.json" ] && [ -f "$run/eval.csv" ] &&
        { [ -f "$run/actor.mpk" ] || [ -f "$run/policy.mpk" ]; }; then
        ln -sfn "$(cd "$run" && pwd)" "$tmp/$algo/$(basename "$run")"
      fi
    done
  done
done
cargo run --release --example benchmark -- \
  --envs InvertedPendulum-v5,InvertedDoublePendulum-v5,Reacher-v5,Hopper-v5,Walker2d-v5 \
  --algos sam,gail-trpo,gail-ppo,bc --seeds 5 --summary-only --out "$tmp"
mkdir -p "$out/figures"
cp "$tmp/summary.csv" "$out/"
# The runner names its own command and the temporary folder; name this script's instead.
{
  echo "Produced by \`tools/grid_summary.sh $out $*\` (working directory: the repository root): the runner's" \
    "\`--summary-only\` over the complete runs of those folders. Scores are normalised:" \
    "(R - R_random) / (R_expert - R_random)."
  tail -n +2 "$tmp/summary.md"
} > "$out/summary.md"
cp "$tmp"/figures/*.png "$out/figures/"
echo "wrote $out/summary.csv, $out/summary.md and $out/figures/"
