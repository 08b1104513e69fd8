#!/bin/bash
# Issue 45: the `paper` baseline at this kernel level (x86-64-v3), seeds 0-4, beside candidate A
# (queue.sh): the grid's paper rows are AVX-512 realisations, not comparable seed by seed.
cd /work/main
B=/work/exp-bin/benchmark
R=/work/runs/one-sam
$B --envs InvertedPendulum-v5 --algos sam --seeds 5 --interactions 10000 --sam-config $R/paper-ip.toml --jobs 1 --out $R/paper-ip
$B --envs InvertedDoublePendulum-v5 --algos sam --seeds 5 --interactions 50000 --sam-config $R/paper.toml --jobs 1 --out $R/paper-idp
echo QUEUE2-DONE
