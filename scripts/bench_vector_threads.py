"""The native vector env on one thread and on all cores against SyncVectorEnv, idle and loaded.

    python scripts/bench_vector_threads.py [--envs 64] [--rounds 3] [--out benchmarks]

Each round times 140 steps of gym.make_vec(<the latest id>, envs) per mode (SyncVectorEnv of
single envs; the native FluidGripVectorEnv with num_threads=1 and with num_threads=cores), with
random objects and precomputed uniform actions, first on the idle host, then with one busy
process per core but one, then with one per core (the loads of a shared machine or of parallel
training runs). Modes alternate inside a round; medians are reported, as ratios to the
SyncVectorEnv of the same load. Writes vector_threads.{json,md} into --out.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_speed import ENV_ID, vector_step_us  # noqa: E402  (the speed benchmark's timing)

from fluidgrip_env.baselines.results_store import out_or_temporary, write_report


def _spin(stop):
    while not stop.is_set():
        pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args()
    args.out = out_or_temporary(args.out, "bench_vector_threads")
    cores = os.cpu_count() or 1
    modes = ("sync", "vector_entry_point/1", "vector_entry_point")
    result = {"command": "python scripts/bench_vector_threads.py " + " ".join(sys.argv[1:]),
              "env_id": ENV_ID, "cores": cores, "envs": args.envs, "loads": {}}
    ctx = mp.get_context("spawn")
    for busy in sorted({0, cores - 1, cores}):
        stop = ctx.Event()
        spinners = [ctx.Process(target=_spin, args=(stop,)) for _ in range(busy)]
        for p in spinners:
            p.start()
        try:
            times = {m: [] for m in modes}
            for _ in range(args.rounds):
                for m in modes:
                    times[m].append(vector_step_us(m, args.envs, 140) * 1e6)
        finally:
            stop.set()
            for p in spinners:
                p.join()
        med = {m: statistics.median(v) for m, v in times.items()}
        result["loads"][f"{busy} busy"] = {
            "us_per_env_step": med, "runs": times,
            "speedup_one_thread": med["sync"] / med[modes[1]],
            "speedup_all_cores": med["sync"] / med[modes[2]]}
    lines = [f"Command: `{result['command'].strip()}`", "",
             f"{args.envs} envs, {cores} cores, median of {args.rounds} rounds of 140 steps, "
             "us per env-step (speed-up over SyncVectorEnv)", "",
             "| host load | SyncVectorEnv | native, 1 thread | native, all cores |",
             "|---|---|---|---|"]
    for load, r in result["loads"].items():
        m = r["us_per_env_step"]
        lines.append(f"| {load} | {m['sync']:.1f} | {m[modes[1]]:.1f} "
                     f"({r['speedup_one_thread']:.2f}x) | {m[modes[2]]:.1f} "
                     f"({r['speedup_all_cores']:.2f}x) |")
    write_report(args.out, "vector_threads", result, "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
