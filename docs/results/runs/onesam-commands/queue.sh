#!/bin/bash
# Issue 45, candidate one-SAM: paper + actor_bc_alpha = 2.5 (policy_average = 1e-4 only adds the
# average's evaluations; training is the same). Seeds 0-4 (development). Rerun to resume.
cd /work/main
B=/work/exp-bin/benchmark
R=/work/runs/one-sam
$B --envs InvertedPendulum-v5 --algos sam --seeds 5 --interactions 10000 --sam-config $R/cand-ip.toml --jobs 1 --out $R/ip
$B --envs InvertedDoublePendulum-v5 --algos sam --seeds 5 --interactions 50000 --sam-config $R/cand.toml --jobs 1 --out $R/idp
for s in 0 1 2 3 4; do
  $B --envs Hopper-v5 --algos sam --seeds 1 --first-seed $s --interactions 200000 --sam-config $R/cand.toml --jobs 1 --out $R/hopper
  $B --envs Walker2d-v5 --algos sam --seeds 1 --first-seed $s --interactions 200000 --sam-config $R/cand.toml --jobs 1 --out $R/walker
done
$B --envs Reacher-v5 --algos sam --seeds 5 --interactions 100000 --sam-config $R/cand.toml --jobs 1 --out $R/reacher
echo QUEUE-DONE
