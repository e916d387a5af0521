"""Time a 32 x 32 sweep of both scripted baselines, locally and on a local Ray instance.

    python scripts/bench_sweep.py [--n 32] [--workers 2]

Runs `fluidgrip sweep` as a user would (a fresh process each, wall time from the shell's view:
interpreter start, imports, pool or Ray start-up, all cells, the maps), checks that both backends
give the same rows cell for cell, and writes sweep.{json,md} and the local run's maps
(sweep_*.png) into --out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(out: str, n: int, workers: int, backend: str) -> float:
    cmd = ["fluidgrip", "sweep", "--radius-cm", f"0.8:2.6:{n}", "--x-cm", f"-1.0:1.0:{n}",
           "--out", out, "--workers", str(workers), "--backend", backend, "--no-progress"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=32, help="grid points per axis (32)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args()
    sys.path.insert(0, ROOT)
    from fluidgrip_env import LATEST
    from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
    from fluidgrip_env.baselines.specs import SCRIPTED
    from fluidgrip_env.baselines.sweep import read_results

    args.out = out_or_temporary(args.out, "bench_sweep")

    tmp = tempfile.mkdtemp()
    wall = {}
    rows = {}
    for backend in ("local", "ray"):
        out = os.path.join(tmp, backend)
        wall[backend] = run(out, args.n, args.workers, backend)
        key = lambda r: (r["policy"], r["radius_cm"], r["x_cm"])  # noqa: E731
        rows[backend] = sorted(read_results(os.path.join(out, "results.csv")), key=key)
    same = rows["local"] == rows["ray"]
    ok = [r for r in rows["local"] if r["status"] == "ok"]
    success = {p: sum(r["is_success"] for r in ok if r["policy"] == p) for p in SCRIPTED}
    cells = args.n * args.n
    result = {"command": "python " + " ".join(sys.argv), "env_id": LATEST,
              "grid": f"{args.n} x {args.n}",
              "policies": 2,
              "episodes": len(rows["local"]), "workers": args.workers,
              "cores": os.cpu_count(), "python": platform.python_version(),
              "wall_local_s": wall["local"], "wall_ray_s": wall["ray"],
              "ray_equals_local_cell_for_cell": same, "success_cells": success,
              "cells": cells}
    write_report(args.out, "sweep", result, (
                 f"# Sweep benchmark\n\nCommand: `{result['command']}` (each backend runs "
                 f"`fluidgrip sweep --radius-cm 0.8:2.6:{args.n} --x-cm -1.0:1.0:{args.n} "
                 f"--workers {args.workers}` in a fresh process; wall time includes start-up "
                 f"and the maps).\n\n"
                 f"| backend | episodes | wall s |\n|---|---|---|\n"
                 f"| local (process pool) | {len(rows['local'])} | {wall['local']:.1f} |\n"
                 f"| ray (local instance) | {len(rows['ray'])} | {wall['ray']:.1f} |\n\n"
                 f"Ray rows equal the local rows cell for cell: {same}.\n"
                 f"Cells with is_success ({LATEST}: phases, hold, release, movement): "
                 f"petri-net {success['petri-net']}/{cells}, "
                 f"no-coordination {success['no-coordination']}/{cells}.\n"))
    for name in ("map_petri-net.png", "diff_petri-net_minus_no-coordination.png"):
        shutil.copy(os.path.join(tmp, "local", name), os.path.join(args.out, "sweep_" + name))
    shutil.rmtree(tmp)
    print(json.dumps(result, indent=2))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
