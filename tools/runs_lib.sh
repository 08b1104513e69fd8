#!/bin/bash
# Shell functions shared by `tools/keep_runs.sh` (sourced, not run).

# complete_run DIR: true when DIR holds a complete benchmark run, the runner's own check: its
# run.json, its evaluations (eval.csv) and its final policy (actor.mpk for SAM, policy.mpk for
# GAIL and BC), as `complete` in examples/benchmark.rs. An unfinished run (checkpoints only) is
# not complete.
complete_run() {
  [ -f "$1/run.json" ] && [ -f "$1/eval.csv" ] &&
    { [ -f "$1/actor.mpk" ] || [ -f "$1/policy.mpk" ]; }
}
