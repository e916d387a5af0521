"""Soak: many steps in one process; resident memory must not grow.

    python scripts/soak.py [--steps 1000000] [--out benchmarks]

Random scenario, random actions, resets at episode end (so every reset path runs too). Resident
memory (VmRSS) is read after a warm-up of 20 000 steps, then every 100 000 steps and at the end.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym
import numpy as np

import fluidgrip_env
from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
from fluidgrip_env.diagnostics import resident_memory_kib as rss_kib

WARM = 20_000  # steps before the first reading (caches, arenas and compiled code settle)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args(argv)
    if not 2 * WARM <= args.steps <= 10**9:
        ap.error(f"--steps must be in {2 * WARM}..{10**9} (twice the warm-up, so that the "
                 f"memory is read after it), got {args.steps}")
    args.out = out_or_temporary(args.out, "soak")
    env = gym.make(fluidgrip_env.LATEST, scenario="random", sensor_noise=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (4096, 8)).astype(np.float32)
    samples = []
    t0 = time.perf_counter()
    episodes = 0
    for i in range(args.steps):
        _, r, term, trunc, _ = env.step(acts[i % 4096])
        if term or trunc:
            env.reset()
            episodes += 1
        if (i + 1 == WARM or (i + 1 > WARM and (i + 1 - WARM) % 100_000 == 0)
                or i + 1 == args.steps):
            samples.append((i + 1, rss_kib()))
    wall = time.perf_counter() - t0
    base = samples[0][1]
    growth_mb = (samples[-1][1] - base) / 1024
    out = {"command": "python scripts/soak.py " + " ".join(sys.argv[1:] if argv is None
                                                            else argv),
           "env_id": fluidgrip_env.LATEST, "steps": args.steps, "episodes": episodes,
           "wall_s": wall,
           "rss_kib": samples, "growth_mb_after_warmup": growth_mb}
    lines = [f"Command: `{out['command'].strip()}`", "",
             f"{args.steps} steps ({episodes} episodes) in {wall:.0f} s; resident memory "
             f"{base / 1024:.1f} MB after {WARM} steps, {samples[-1][1] / 1024:.1f} MB at the end: "
             f"growth {growth_mb:+.2f} MB", "", "| steps | VmRSS (MB) |", "|---|---|"]
    lines += [f"| {s} | {k / 1024:.1f} |" for s, k in samples]
    write_report(args.out, "soak", out, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
