#!/usr/bin/env bash
# Open-ended fuzzing of every loader with cargo-fuzz (libFuzzer, AddressSanitizer), nightly Rust.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET]     (default 300)
#
# Needs `rustup toolchain install nightly` and `cargo install cargo-fuzz`. Writes the seed corpus
# (the valid fixtures, configs and the checkpoint files of a tiny SAM and GAIL run) with the
# mutation test, then runs each target; crashes land in fuzz/artifacts/<target>/ and fail the
# script (keep a fixed one as a regression in tests/fixtures/fuzz/). docs/RELIABILITY.md records
# what the runs found.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-300}"
SAM_FUZZ_CORPUS="$PWD/fuzz/corpus" cargo test --test hostile_inputs -q > /dev/null
for target in demos_npz demos_hdf5 config checkpoint; do
  echo "== $target: ${secs}s, corpus $(ls fuzz/corpus/$target | wc -l) seeds"
  (cd fuzz && cargo +nightly fuzz run "$target" "corpus/$target" -- \
      -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=512 -print_final_stats=1 2>&1 \
      | grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==ERROR|SUMMARY)" || true)
  if [ -n "$(find fuzz/artifacts/"$target" -name 'crash-*' -o -name 'oom-*' -o -name 'leak-*' 2>/dev/null)" ]; then
    echo "$target: failures in fuzz/artifacts/$target" >&2
    exit 1
  fi
done
