#!/usr/bin/env bash
# SAM over MPI against the one-process engine (docs/MPI.md). Needs openmpi-bin, libopenmpi-dev
# and libclang-dev. Exits non-zero on any mismatch.
#  0. A process no MPI launcher started does not initialise MPI (no Open MPI singleton daemon,
#     `orted --singleton-died-pipe`, appears while it runs); `SAM_MPI=1` makes it (so the check
#     can fail), and a bad `SAM_MPI` is refused with a message naming it.
#  1. `mpirun -np 2` with threads = 1 equals one process with threads = 2, byte for byte
#     (eval.csv; metrics.csv but for the wall-clock columns).
#  2. An MPI run resumed under `mpirun -np 2` from an early checkpoint equals the uninterrupted one.
#  3. Resuming it without mpirun (another process count) is refused.
#  4. GAIL: `mpirun -np 2` with 2 workers equals one process with 2 worker threads.
#  5. One rank failing (rank 1 cannot write its checkpoint files) ends the whole job, no hang,
#     with that rank's message.
#  6. Rank 0 refusing to start (its run directory holds a run) ends the whole job with its
#     message, and `--overwrite` replaces the run: rank 0 alone removes it, and the new run
#     equals step 1's.
#
# Hangs: every job runs under a watchdog (LIMIT seconds, default 300; each job takes 2-10 s
# here). CI once spent its last 30 minutes inside step 1 without a word (the job neither ended
# nor printed; 80 looped runs here never hung). A job that outlives the limit gets the
# backtraces of mpirun and of every rank printed (gdb, when installed: it tells a hang in Open
# MPI's start-up from one in our collectives), is killed, and its step is run once more from
# scratch, saying so; a second hang, or any other failure, fails the check.
# Open MPI is kept to this machine: shared memory and loopback only (a one-machine check needs
# no network, and start-up probing a sandbox's interfaces is a known source of hangs).
set -euo pipefail
cd "$(dirname "$0")/.."
# The build goes through clippy-driver when it is installed: the MPI configuration's lints
# (clippy's and rustc's, `-D warnings`; registry crates' lints are capped by cargo) come out of
# the same compilation as the binaries, so CI needs no separate `cargo clippy --features mpi`
# (6 of its minutes). The examples' code and sam-algos' are all the code `mpi` changes.
lint=()
if command -v clippy-driver > /dev/null; then
  lint=(env RUSTC_WORKSPACE_WRAPPER=clippy-driver RUSTFLAGS="${RUSTFLAGS:-} -D warnings")
fi
"${lint[@]}" cargo build --release --features mpi --example train_sam --example train_gail
bin=target/release/examples/train_sam
gail=target/release/examples/train_gail
mpi=(mpirun -np 2)
if [ "$(id -u)" = 0 ]; then mpi=(mpirun --allow-run-as-root --oversubscribe -np 2); fi
export OMPI_MCA_btl=self,vader OMPI_MCA_oob_tcp_if_include=lo
limit=${LIMIT:-300}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# watched LOG CMD...: runs CMD (output to LOG) and returns its status, or 124 after $limit
# seconds, when the backtraces of the job's processes are printed and the job is killed. While
# it runs, the command named by $on_tick (if set) runs every 0.1 s.
watched() {
  local log=$1 pid ticks=0 p
  shift
  "$@" > "$log" 2>&1 &
  pid=$!
  while kill -0 "$pid" 2> /dev/null; do
    if [ "$ticks" -ge $((limit * 10)) ]; then
      echo "HANG: no end after ${limit} s: $*"
      for p in $(pgrep -f "mpirun|orted|$bin|$gail" || true); do
        echo "--- pid $p: $(tr '\0' ' ' < "/proc/$p/cmdline" 2> /dev/null | cut -c1-160)"
        if command -v gdb > /dev/null; then
          timeout 60 gdb -p "$p" -batch -ex "thread apply all bt" 2> /dev/null \
            | awk '/^Thread/ { print } /^#[0-7] / { print substr($0, 1, 180) }' | head -120 || true
        fi
      done
      echo "--- its output so far:"
      tr '\r' '\n' < "$log" | tail -20
      pkill -KILL -f "$bin|$gail" || true
      kill -KILL "$pid" 2> /dev/null || true
      wait "$pid" 2> /dev/null || true
      return 124
    fi
    if [ -n "${on_tick:-}" ]; then "$on_tick"; fi
    sleep 0.1
    ticks=$((ticks + 1))
  done
  wait "$pid"
}

# fails MESSAGE LOG CMD...: runs CMD watched, expecting it to fail: returns 0 if it failed, 124
# if it hung, and 1 after printing MESSAGE if it succeeded.
fails() {
  local what=$1 rc=0
  shift
  watched "$@" || rc=$?
  if [ "$rc" -eq 0 ]; then
    echo "$what"
    return 1
  fi
  if [ "$rc" -eq 124 ]; then return 124; fi
}

# step NAME: runs the function NAME; after a hang (124) once more, from scratch.
step() {
  local rc=0
  "$1" || rc=$?
  if [ "$rc" -eq 124 ]; then
    echo "$1 hung (backtraces above); running it once more from scratch"
    rc=0
    "$1" || rc=$?
  fi
  if [ "$rc" -ne 0 ]; then
    echo "$1 FAILED (status $rc)"
    exit 1
  fi
}

args=(--env InvertedPendulum-v5 --interactions 960 --seed 0)
printf 'threads = 2\ncheckpoint_every = 20\nkeep_checkpoints = 5\n' > "$tmp/threads.toml"
printf 'checkpoint_every = 20\nkeep_checkpoints = 5\n' > "$tmp/mpi.toml"
same() { # eval.csv equal and metrics.csv equal without the wall-clock columns
  cmp "$1/eval.csv" "$2/eval.csv" \
    && cmp <(cut -d, -f1,2,4-12 "$1/metrics.csv") <(cut -d, -f1,2,4-12 "$2/metrics.csv")
}

# run_alone ENV...: a short SAM run alone (watched) with ENV set; $tmp/singleton exists after it
# if an Open MPI singleton daemon appeared at any time while it ran.
note_singleton() {
  if pgrep -f -- "--singleton-died-pipe" > /dev/null; then touch "$tmp/singleton"; fi
}
run_alone() {
  rm -rf "$tmp/alone" "$tmp/singleton"
  on_tick=note_singleton watched "$tmp/alone.txt" env "$@" "$bin" --env InvertedPendulum-v5 \
    --interactions 320 --seed 0 --out "$tmp/alone"
}

alone_without_mpi() {
  run_alone SAM_MPI=1 || return
  if [ ! -f "$tmp/singleton" ]; then
    echo "0. FAILED: SAM_MPI=1 started no singleton daemon (the check cannot see one)"
    return 1
  fi
  run_alone || return
  if [ -f "$tmp/singleton" ]; then
    echo "0. FAILED: a process without a launcher initialised MPI"
    return 1
  fi
  fails "0. FAILED: SAM_MPI=yes was accepted" "$tmp/bad.txt" env SAM_MPI=yes "$bin" \
    --env InvertedPendulum-v5 --interactions 16 --out "$tmp/bad" || return
  grep -q "SAM_MPI" "$tmp/bad.txt" || { cat "$tmp/bad.txt"; return 1; }
  echo "0. alone, the MPI build does not initialise MPI (SAM_MPI=1 does; SAM_MPI=yes refused)"
}

threads_equal_mpi() {
  rm -rf "$tmp/threads" "$tmp/mpi"
  watched "$tmp/threads.txt" "$bin" "${args[@]}" --config "$tmp/threads.toml" \
    --out "$tmp/threads" || return
  watched "$tmp/mpi.txt" "${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" \
    --out "$tmp/mpi" || return
  same "$tmp/threads" "$tmp/mpi" || return
  echo "1. mpirun -np 2 == 2 threads: identical"
}

resume_equal() {
  rm -rf "$tmp/resumed"
  cp -r "$tmp/mpi" "$tmp/resumed"
  rm -rf "$tmp/resumed/checkpoints/iter-000000040" "$tmp/resumed/checkpoints/iter-000000060"
  watched "$tmp/resumed.txt" "${mpi[@]}" "$bin" --resume "$tmp/resumed" || return
  same "$tmp/mpi" "$tmp/resumed" || return
  echo "2. resumed under mpirun == uninterrupted: identical"
}

other_count_refused() {
  fails "3. FAILED: a 2-process checkpoint resumed in 1 process" "$tmp/refused.txt" \
    "$bin" --resume "$tmp/resumed" || return
  grep -q "written by 2 process" "$tmp/refused.txt" || return
  echo "3. other process count refused"
}

gail_equal() {
  local gargs=(--env InvertedPendulum-v5 --interactions 16384 --seed 0 --workers 2)
  rm -rf "$tmp/gail-threads" "$tmp/gail-mpi"
  watched "$tmp/gail-threads.txt" "$gail" "${gargs[@]}" --out "$tmp/gail-threads" || return
  watched "$tmp/gail-mpi.txt" "${mpi[@]}" "$gail" "${gargs[@]}" --out "$tmp/gail-mpi" || return
  cmp "$tmp/gail-threads/eval.csv" "$tmp/gail-mpi/eval.csv" || return
  cmp <(cut -d, -f1-3,5-17 "$tmp/gail-threads/metrics.csv") \
    <(cut -d, -f1-3,5-17 "$tmp/gail-mpi/metrics.csv") || return
  echo "4. GAIL mpirun -np 2 == 2 worker threads: identical"
}

failing_rank_ends_job() {
  rm -rf "$tmp/fail"
  mkdir -p "$tmp/fail/checkpoints/.iter-000000020.tmp/c2-state.msgpack"
  fails "5. FAILED: the job succeeded although rank 1 could not write" "$tmp/fail.txt" \
    "${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" --out "$tmp/fail" || return
  # The first rank to abort wins the race to the terminal: rank 1 with its own error, or rank 0
  # with rank 1's error carried in the checkpoint's status exchange. Either names the file.
  if ! grep -q "Error on MPI rank [01] of 2: .*c2-state.msgpack: Is a directory" "$tmp/fail.txt"
  then
    echo "5. FAILED: no rank reported rank 1's error:"
    cat "$tmp/fail.txt"
    return 1
  fi
  echo "5. a failing rank ends the job with its message: $(tr '\r' '\n' < "$tmp/fail.txt" \
    | grep -m1 -o 'Error on MPI rank [01] of 2: .*c2-state.msgpack.*')"
}

refusal_ends_job() {
  fails "6. FAILED: a second run into a run directory was accepted" "$tmp/exists.txt" \
    "${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" --out "$tmp/mpi" || return
  if ! grep -q "Error on MPI rank 0 of 2: .*already holds a run" "$tmp/exists.txt"; then
    echo "6. FAILED: rank 0's refusal was not reported:"
    cat "$tmp/exists.txt"
    return 1
  fi
  rm -rf "$tmp/again"
  cp -r "$tmp/mpi" "$tmp/again"
  watched "$tmp/again.txt" "${mpi[@]}" "$bin" "${args[@]}" --config "$tmp/mpi.toml" \
    --out "$tmp/again" --overwrite || return
  same "$tmp/mpi" "$tmp/again" || return
  echo "6. rank 0's refusal ends the job with its message; --overwrite under mpirun == step 1"
}

step alone_without_mpi
step threads_equal_mpi
step resume_equal
step other_count_refused
step gail_equal
step failing_rank_ends_job
step refusal_ends_job
