#!/usr/bin/env bash
# SAM over MPI against the one-process engine (docs/MPI.md). Needs openmpi-bin, libopenmpi-dev
# and libclang-dev. Exits non-zero on any mismatch.
#  1. `mpirun -np 2` with threads = 1 equals one process with threads = 2, byte for byte
#     (eval.csv; metrics.csv but for the wall-clock columns).
#  2. An MPI run resumed under `mpirun -np 2` from an early checkpoint equals the uninterrupted one.
#  3. Resuming it without mpirun (another process count) is refused.
#  4. GAIL: `mpirun -np 2` with 2 workers equals one process with 2 worker threads.
#  5. One rank failing (rank 1 cannot write its checkpoint files) ends the whole job, no hang,
#     with that rank's message.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --features mpi --example train_sam --example train_gail
bin=target/release/examples/train_sam
gail=target/release/examples/train_gail
mpi=(mpirun -np 2)
if [ "$(id -u)" = 0 ]; then mpi=(mpirun --allow-run-as-root --oversubscribe -np 2); fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
args=(--env InvertedPendulum-v5 --interactions 960 --seed 0)
printf 'threads = 2\ncheckpoint_every = 20\nkeep_checkpoints = 5\n' > "$tmp/threads.toml"
printf 'checkpoint_every = 20\nkeep_checkpoints = 5\n' > "$tmp/mpi.toml"
same() { # eval.csv equal and metrics.csv equal without the wall-clock columns
  cmp "$1/eval.csv" "$2/eval.csv"
  cmp <(cut -d, -f1,2,4-12 "$1/metrics.csv") <(cut -d, -f1,2,4-12 "$2/metrics.csv")
}
"$bin" "${args[@]}" --config "$tmp/threads.toml" --out "$tmp/threads" > /dev/null
"${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" --out "$tmp/mpi" > /dev/null
same "$tmp/threads" "$tmp/mpi" && echo "1. mpirun -np 2 == 2 threads: identical"
cp -r "$tmp/mpi" "$tmp/resumed"
rm -rf "$tmp/resumed/checkpoints/iter-000000040" "$tmp/resumed/checkpoints/iter-000000060"
"${mpi[@]}" "$bin" --resume "$tmp/resumed" > /dev/null
same "$tmp/mpi" "$tmp/resumed" && echo "2. resumed under mpirun == uninterrupted: identical"
if "$bin" --resume "$tmp/resumed" > "$tmp/refused.txt" 2>&1; then
  echo "3. FAILED: a 2-process checkpoint resumed in 1 process"; exit 1
fi
grep -q "written by 2 process" "$tmp/refused.txt" && echo "3. other process count refused"
gargs=(--env InvertedPendulum-v5 --interactions 16384 --seed 0 --workers 2)
"$gail" "${gargs[@]}" --out "$tmp/gail-threads" > /dev/null
"${mpi[@]}" "$gail" "${gargs[@]}" --out "$tmp/gail-mpi" > /dev/null
cmp "$tmp/gail-threads/eval.csv" "$tmp/gail-mpi/eval.csv"
cmp <(cut -d, -f1-3,5-17 "$tmp/gail-threads/metrics.csv") <(cut -d, -f1-3,5-17 "$tmp/gail-mpi/metrics.csv")
echo "4. GAIL mpirun -np 2 == 2 worker threads: identical"
mkdir -p "$tmp/fail/checkpoints/.iter-000000020.tmp/c2-state.msgpack"
if timeout 300 "${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" --out "$tmp/fail" \
    > "$tmp/fail.txt" 2>&1; then
  echo "5. FAILED: the job succeeded although rank 1 could not write"; exit 1
fi
# The first rank to abort wins the race to the terminal: rank 1 with its own error, or rank 0
# with rank 1's error carried in the checkpoint's status exchange. Either names the file.
if ! grep -q "Error on MPI rank [01] of 2: .*c2-state.msgpack: Is a directory" "$tmp/fail.txt"; then
  echo "5. FAILED: no rank reported rank 1's error:"; cat "$tmp/fail.txt"; exit 1
fi
echo "5. a failing rank ends the job with its message: $(tr '\r' '\n' < "$tmp/fail.txt" | grep -m1 -o 'Error on MPI rank [01] of 2: .*c2-state.msgpack.*')"
