#!/usr/bin/env python3
"""Lists the scalars of a run's TensorBoard event files with TensorBoard's own reader.

    python3 tools/tb_check.py RUN_DIR [TAG ...]

Needs `pip install tensorboard`. Prints each tag with its number of points and its last step
and value; exits 1 if a TAG given is missing or there are no scalars at all.
"""
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def main() -> int:
    run, wanted = sys.argv[1], sys.argv[2:]
    acc = EventAccumulator(f"{run}/tb", size_guidance={"scalars": 0})
    acc.Reload()
    tags = acc.Tags()["scalars"]
    for tag in sorted(tags):
        points = acc.Scalars(tag)
        last = points[-1]
        print(f"{tag:36s} {len(points):6d} points, last step {last.step:8d}: {last.value:.6g}")
    missing = [t for t in wanted if t not in tags]
    if missing or not tags:
        print(f"missing: {missing or 'every scalar'}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
