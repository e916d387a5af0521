"""Recompute a benchmark folder's paired verdicts from its records.csv, with the current tests.

    python scripts/recompute_paired.py benchmarks/learned/v7            # prints the table
    python scripts/recompute_paired.py benchmarks/learned/v7 --write    # rewrites the files

The episodes are not rerun: `records.csv` holds every episode a benchmark ran. With `--write`
the folder's paired.csv, the "paired" entry of benchmark.json and the paired table of
summary.md are replaced, each file atomically (`results_store.atomic_write`).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys

PAIRED_INTRO = "\n\nOn the held-out objects, each policy against the Petri net on the same objects:"


def read_records(path: str) -> list[dict]:
    """records.csv's rows with their numbers as numbers (NaN for a failed episode's)."""
    numeric = ("object", "success", "failed", "phase2", "q_e", "n_uv", "n_up", "movement_cm",
               "return")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in numeric:
            if k in r:
                r[k] = int(r[k]) if k == "object" else float(r[k])
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", help="a benchmark's --out folder (records.csv, benchmark.json)")
    ap.add_argument("--write", action="store_true",
                    help="rewrite paired.csv, benchmark.json and summary.md in the folder")
    args = ap.parse_args(argv)
    from fluidgrip_env.baselines.benchmark import _csv
    from fluidgrip_env.baselines.paired import compare, format_paired
    from fluidgrip_env.baselines.results_store import atomic_write

    paths = {n: os.path.join(args.folder, n) for n in
             ("records.csv", "benchmark.json", "summary.md", "paired.csv")}
    for name in ("records.csv", "benchmark.json", "summary.md"):
        if not os.path.isfile(paths[name]):
            print(f"error: {args.folder}: no {name}", file=sys.stderr)
            return 2
    paired = compare(read_records(paths["records.csv"]))
    table = format_paired(paired)
    if not args.write:
        print(table)
        return 0
    with open(paths["benchmark.json"]) as fh:
        bench = json.load(fh)
    with open(paths["summary.md"]) as fh:
        summary = fh.read()
    head, sep, rest = summary.partition(PAIRED_INTRO)
    tail = rest[rest.index("\n\nEvaluation wall time"):] if sep else ""
    if not sep or not tail:
        print(f"error: {paths['summary.md']}: no paired table to replace", file=sys.stderr)
        return 2
    bench["paired"] = paired
    atomic_write(paths["paired.csv"], _csv(paired))
    atomic_write(paths["benchmark.json"], json.dumps(bench, indent=2))
    atomic_write(paths["summary.md"], head + PAIRED_INTRO + "\n\n" + table + tail)
    print(f"rewrote {paths['paired.csv']}, {paths['benchmark.json']}, {paths['summary.md']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
