#!/usr/bin/env bash
# Times a build on a late phase of a run: copies RUN_DIR's checkpoint CKPT (e.g.
# iter-000007500) into a scratch directory, resumes it with BIN and stops when metrics.csv
# reaches STEPS more interactions. Prints the wall time. Run it with nothing else running.
#   tools/time_resume.sh BIN RUN_DIR CKPT STEPS
set -euo pipefail
bin=$1; src=$2; ckpt=$3; steps=$4
d=$(mktemp -d)/run
pid=""
trap '[ -n "$pid" ] && kill "$pid" 2>/dev/null || true; rm -rf "$(dirname "$d")"' EXIT
mkdir -p "$d/checkpoints"
for f in "$src"/*; do if [ -f "$f" ]; then cp "$f" "$d/"; fi; done
cp -r "$src/checkpoints/$ckpt" "$d/checkpoints/"
start=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['interactions'])" \
  "$d/checkpoints/$ckpt/meta.json")
# Rows after the checkpoint would end the wait at once; the resume cuts them anyway.
for f in metrics.csv eval.csv; do
  awk -F, -v n="$start" 'NR == 1 || $2 <= n' "$d/$f" > "$d/$f.cut" && mv "$d/$f.cut" "$d/$f"
done
target=$((start + steps))
t0=$(date +%s.%N)
"$bin" --resume "$d" > /dev/null 2>&1 &
pid=$!
while kill -0 "$pid" 2>/dev/null; do
  last=$(tail -n 1 "$d/metrics.csv" | cut -d, -f2)
  if [ "$last" -ge "$target" ] 2>/dev/null; then break; fi
  sleep 0.5
done
t1=$(date +%s.%N)
echo "$start -> $target interactions: $(python3 -c "print(round($t1 - $t0, 1))") s"
