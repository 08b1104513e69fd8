#!/usr/bin/env python3
"""Per-run statistics of the normalised evaluation score that docs/RESULTS.md quotes.

    python3 tools/run_stats.py [--until N] RUN_DIR [RUN_DIR ...]

A RUN_DIR is a run directory of the benchmark runner or a training example, or its kept record
under docs/results/runs/ (`<algo>/<task>-s<seed>`). For each evaluation log in it (`eval.csv`;
also `eval_online.csv`, the online actor of a SAM run with `policy_average`) this prints, on the
normalised score (R - R_random) / (R_expert - R_random) with R_expert and R_random read from the
run's run.json (the demonstrations' mean return and the task's random-policy return, as the
runner's summary uses them):

- `first0.9`: interactions at the first evaluation scoring 0.9 or more (`never` otherwise);
- `best`, `last10` (mean of the last ten evaluations), `final`;
- `fifths`: the mean score of the evaluations in each fifth of the run, in order of
  interactions (the evaluations split into five equal counts; a remainder of fewer than five is
  left out of the last fifth);
- `after0.9`: from the first evaluation at 0.9 on, the number of evaluations at >= 0.9, below
  0.75, and in all (`-` if 0.9 was never reached).

An evaluation's score is the mean of its episodes' returns (eval.csv columns
`seed,interactions,episode,return,length`). Exits 1 if a RUN_DIR has no run.json or no
evaluation log. `--until N` keeps the evaluations at N interactions or fewer: the statistics of
the same run at a budget of N (a run of N continued with the runner's `--extend` is bit-identical
to one of the longer budget, so its first N interactions are the shorter run). Only the standard
library is used.
"""
import csv
import json
import os
import sys

LOGS = ("eval.csv", "eval_online.csv")


def scores(path, expert, random):
    """The (interactions, normalised score) of each evaluation in `path`, in file order."""
    by_step = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            by_step.setdefault(int(row["interactions"]), []).append(float(row["return"]))
    return [(k, (sum(v) / len(v) - random) / (expert - random)) for k, v in by_step.items()]


def stats(points):
    """The statistics printed for one log, as a dict."""
    values = [s for _, s in points]
    first = next((k for k, s in points if s >= 0.9), None)
    last = values[-10:]
    k = len(values) // 5
    fifths = [sum(values[i * k:(i + 1) * k]) / k for i in range(5)] if k else []
    after = [s for x, s in points if first is not None and x >= first]
    return {
        "first": first,
        "best": max(values),
        "last10": sum(last) / len(last),
        "final": values[-1],
        "fifths": fifths,
        "after": (sum(s >= 0.9 for s in after), sum(s < 0.75 for s in after), len(after))
        if after
        else None,
    }


def line(name, log, st, points):
    first = "never" if st["first"] is None else str(st["first"])
    fifths = " ".join(f"{x:.2f}" for x in st["fifths"]) or "-"
    after = "-" if st["after"] is None else "/".join(str(n) for n in st["after"])
    return (
        f"{name} {log}: evals {len(points)} to {points[-1][0]} first0.9 {first} "
        f"best {st['best']:.3f} last10 {st['last10']:.3f} final {st['final']:.3f} "
        f"fifths {fifths} after0.9 {after}"
    )


def main(argv):
    if not argv:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    until = None
    if argv[0] == "--until":
        if len(argv) < 3 or not argv[1].isdigit():
            print("--until takes a number of interactions and then run directories", file=sys.stderr)
            return 2
        until, argv = int(argv[1]), argv[2:]
    status = 0
    for run in argv:
        run = run.rstrip("/")
        meta = os.path.join(run, "run.json")
        if not os.path.isfile(meta):
            print(f"{run}: no run.json (give a run directory)", file=sys.stderr)
            status = 1
            continue
        with open(meta) as f:
            info = json.load(f)
        expert, random = info["expert"]["return_mean"], info["random_return"]
        name = os.path.join(os.path.basename(os.path.dirname(run)), os.path.basename(run))
        found = False
        for log in LOGS:
            path = os.path.join(run, log)
            if not os.path.isfile(path):
                continue
            points = [p for p in scores(path, expert, random) if until is None or p[0] <= until]
            if not points:
                continue
            found = True
            # The CPU's SIMD level (run.json's `simd`, recorded since 2026-12-21): runs of
            # one seed reproduce bit for bit only at the same level.
            simd = info.get("simd") or "simd ?"
            print(line(name, log, stats(points), points) + f" [{simd}]")
        if not found:
            within = "" if until is None else f" at or below --until {until} interactions"
            print(f"{run}: no evaluations{within} in {' or '.join(LOGS)}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
