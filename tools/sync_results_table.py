#!/usr/bin/env python3
"""Copy the grid table of docs/results/summary.md into docs/RESULTS.md.

    python3 tools/sync_results_table.py

`tools/grid_summary.sh` rewrites docs/results/summary.md; RESULTS.md quotes the same table in
its grid section. This replaces RESULTS.md's first table that starts with
"| task | algorithm |" (up to the next blank line) by summary.md's. Run from the repository
root; the file is written to a temporary name and renamed.
"""
import os
import sys

HEAD = "| task | algorithm |"


def table(text, path):
    start = text.find(HEAD)
    if start < 0:
        sys.exit(f"{path}: no table starting with '{HEAD}'")
    end = text.find("\n\n", start)
    return start, (len(text.rstrip("\n")) if end < 0 else end)


def main():
    results, summary = "docs/RESULTS.md", "docs/results/summary.md"
    with open(results) as f:
        res = f.read()
    with open(summary) as f:
        summ = f.read()
    si, sj = table(summ, summary)
    ri, rj = table(res, results)
    new = res[:ri] + summ[si:sj] + res[rj:]
    if new == res:
        print(f"{results}: table already up to date")
        return
    tmp = results + ".tmp"
    with open(tmp, "w") as f:
        f.write(new)
    os.replace(tmp, results)
    print(f"{results}: table replaced ({summ[si:sj].count(chr(10)) + 1} lines)")


if __name__ == "__main__":
    main()
