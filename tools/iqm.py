#!/usr/bin/env python3
"""Interquartile mean of the last-ten score over seeds, with a 95% bootstrap interval (rliable).

    python3 tools/iqm.py [--log eval.csv|eval_online.csv] [--until N] RUN_DIR [RUN_DIR ...]

Each RUN_DIR is one seed's run directory (or its kept record): its `run.json` gives the expert's
and the random policy's returns, its evaluation log (`--log`, default `eval.csv`: the saved
policy; `eval_online.csv`: the online actor of a SAM run with a policy average) the scores.
Per run: the last-ten score (the mean normalised score of its last ten evaluations, as
tools/run_stats.py and the runner's summary compute it) and the interactions at its first
evaluation at 0.9 or more. Over the runs:

- `iqm`: the interquartile mean of the last-ten scores (the mean of the middle half, rliable's
  `IQM`, Agarwal et al. 2021: `scipy.stats.trim_mean(x, 0.25)`, which cuts `floor(n / 4)` runs
  from each end), with a 95% percentile bootstrap interval over runs (10 000 resamples of the
  runs with replacement, seeded: the same input gives the same interval);
- `at_bar`: how many runs have a last-ten score of 0.9 or more;
- `to_0.9`: the median of the first-0.9 interactions over the runs that reached it, their
  smallest and largest, and how many reached it.

Only the standard library is used.
"""
import argparse
import csv
import json
import os
import random
import statistics
import sys

RESAMPLES = 10_000


def scores(path, expert, rnd, until=None):
    by_step = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            k = int(row["interactions"])
            if until is None or k <= until:
                by_step.setdefault(k, []).append(float(row["return"]))
    return [(k, (sum(v) / len(v) - rnd) / (expert - rnd)) for k, v in by_step.items()]


def iqm(values):
    """scipy.stats.trim_mean(values, 0.25)."""
    v = sorted(values)
    cut = int(0.25 * len(v))
    kept = v[cut:len(v) - cut]
    return sum(kept) / len(kept)


def bootstrap(values, stat, seed=0):
    """The 2.5% and 97.5% percentiles of `stat` over RESAMPLES resamples of `values`."""
    rng = random.Random(seed)
    n = len(values)
    boot = sorted(stat([values[rng.randrange(n)] for _ in range(n)]) for _ in range(RESAMPLES))
    return boot[int(0.025 * RESAMPLES)], boot[int(0.975 * RESAMPLES) - 1]


def summarise(dirs, log="eval.csv", until=None):
    last10, first = [], []
    for d in dirs:
        with open(os.path.join(d, "run.json")) as f:
            info = json.load(f)
        expert, rnd = info["expert"]["return_mean"], info["random_return"]
        pts = scores(os.path.join(d, log), expert, rnd, until)
        if not pts:
            sys.exit(f"{d}/{log}: no evaluations")
        vals = [s for _, s in pts]
        last10.append(sum(vals[-10:]) / len(vals[-10:]))
        first.append(next((k for k, s in pts if s >= 0.9), None))
    lo, hi = bootstrap(last10, iqm)
    reached = sorted(k for k in first if k is not None)
    return {
        "runs": len(dirs),
        "iqm": iqm(last10),
        "ci": (lo, hi),
        "at_bar": sum(s >= 0.9 for s in last10),
        "last10": last10,
        "to_0.9": (statistics.median(reached), reached[0], reached[-1]) if reached else None,
        "reached": len(reached),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--log", default="eval.csv")
    ap.add_argument("--until", type=int)
    ap.add_argument("dirs", nargs="+")
    a = ap.parse_args()
    s = summarise(a.dirs, a.log, a.until)
    per = " ".join(f"{x:.3f}" for x in s["last10"])
    to = s["to_0.9"]
    to = f"{to[0]:.0f} ({to[1]}-{to[2]}), {s['reached']} of {s['runs']}" if to else f"never, 0 of {s['runs']}"
    print(
        f"{a.log}: last ten IQM {s['iqm']:.3f} [{s['ci'][0]:.3f}, {s['ci'][1]:.3f}] over {s['runs']} runs "
        f"({per}); at the bar {s['at_bar']} of {s['runs']}; to 0.9: {to}"
    )


if __name__ == "__main__":
    main()
