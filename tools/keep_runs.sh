#!/bin/bash
# Keep the record of a benchmark `--out` folder's complete runs in the repository.
#
#   tools/keep_runs.sh RUN_ROOT DEST
#
# Run directories hold checkpoints (replays, optimiser states: hundreds of MB) and live outside
# git, so they are lost with the machine. What a summary, a figure or an evaluation needs is
# small: per complete run (`<algo>/<task>-s<seed>` under RUN_ROOT) this copies run.json,
# config.json, eval.csv, eval_online.csv (SAM with a policy average), the final policy with its
# normaliser (actor/policy .mpk/.json, obs_norm.json; tens of KB) and the header and last row of
# metrics.csv (wall time, final statistics) to DEST/<algo>/<task>-s<seed>,
# which `tools/rebuild_results.py` (through the runner's `--summary-only`) reads like the run
# itself once docs/results/manifest.toml names it.
# An existing copy is replaced. Run from the repository root.
set -euo pipefail
. "$(dirname "$0")/runs_lib.sh"
root=$1
dest=$2
kept=0
for run in "$root"/*/*/; do
  run=${run%/}
  # Complete runs only, as the runner checks.
  if complete_run "$run"; then
    to="$dest/$(basename "$(dirname "$run")")/$(basename "$run")"
    rm -rf "$to.tmp"
    mkdir -p "$to.tmp"
    for f in run.json config.json eval.csv eval_online.csv actor.mpk actor.json policy.mpk \
      policy.json obs_norm.json; do
      if [ -f "$run/$f" ]; then cp "$run/$f" "$to.tmp/"; fi
    done
    # metrics.csv (one row per iteration, MBs): its header and last row only, which hold the
    # run's wall time and final statistics that the summary reads.
    if [ -f "$run/metrics.csv" ]; then
      { head -n 1 "$run/metrics.csv"; tail -n 1 "$run/metrics.csv"; } > "$to.tmp/metrics.csv"
    fi
    rm -rf "$to"
    mv "$to.tmp" "$to"
    kept=$((kept + 1))
  fi
done
echo "kept $kept complete runs of $root in $dest"
