#!/usr/bin/env bash
# Regenerate the shipped experts (data/experts/) and demonstrations (data/demos/).
# Each line is the exact command that produced the shipped files (seed 0, TD3, one thread).
# Wall time on the 2-core machine: see data/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --example train_expert --example record_demos
T=./target/release/examples/train_expert
R=./target/release/examples/record_demos
C=data/experts/configs

$T --env InvertedPendulum-v5 --steps 30000 --seed 0 --eval-every 3000 --start-steps 1000 --config $C/td3_64_fast.json
$T --env InvertedDoublePendulum-v5 --steps 60000 --seed 0 --eval-every 10000 --start-steps 10000 --config $C/td3_256_b100.json
$T --env Reacher-v5 --steps 150000 --seed 0 --eval-every 10000 --start-steps 10000 --config $C/td3_256_b100.json
$T --env Hopper-v5 --steps 430000 --seed 0 --eval-every 10000 --config $C/td3_256_b100.json
$T --env Walker2d-v5 --steps 590000 --seed 0 --eval-every 10000 --config $C/td3_256_b100.json

for id in InvertedPendulum-v5 InvertedDoublePendulum-v5 Reacher-v5 Hopper-v5 Walker2d-v5; do
  mkdir -p data/experts/$id
  # The best 10-episode evaluation, except Reacher, whose final actor was better over 32 episodes.
  which=actor_best; [ "$id" = Reacher-v5 ] && which=actor_final
  cp runs/expert/$id-s0/$which.mpk data/experts/$id/actor.mpk
  cp runs/expert/$id-s0/$which.json data/experts/$id/actor.json
  cp runs/expert/$id-s0/metrics.csv data/experts/$id/training_metrics.csv
  $R --env $id --policy data/experts/$id/actor.mpk --episodes 32 --seed 0 --out data/demos/$id.npz
done

# The stochastic expert (issue 15's harder demonstrations): the same actors with Gaussian action
# noise of 0.1 half action ranges (TD3's exploration noise), seeded by --seed.
for id in Hopper-v5 Walker2d-v5; do
  $R --env $id --policy data/experts/$id/actor.mpk --episodes 32 --seed 0 --action-noise 0.1 --out data/demos-noisy/$id.npz
done
