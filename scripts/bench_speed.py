"""Env-step speed of FluidGrip-v0 against peers run in the same process.

    python scripts/bench_speed.py [--episodes 20] [--out benchmarks]

Actions are precomputed (the plan, as the uncoordinated baseline sends it); envs are reset at
episode end, as in training. Peers: CartPole-v1 always, InvertedPendulum-v5 where MuJoCo is
installed (`pip install "gymnasium[mujoco]"`). Rounds alternate between envs and the medians are
compared, because this machine is shared and noisy. Also times the paper evaluation (12 runs).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import fluidgrip_env  # noqa: F401


def time_fluidgrip(steps: int) -> float:
    env = gym.make("FluidGrip-v0", scenario=1)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    acts = [u.reference_to_action(info["plan"]["phi_r"][k], info["plan"]["m_r"][k])
            for k in range(u.k_max)]
    k = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(acts[k])
        k += 1
        if term or trunc:
            env.reset()
            k = 0
    return (time.perf_counter() - t0) / steps


def time_peer(env_id: str, steps: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [env.action_space.sample() for _ in range(1000)]
    rng.shuffle(acts)
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, term, trunc, _ = env.step(acts[i % 1000])
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t0) / steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out", default="benchmarks")
    args = ap.parse_args(argv)
    peers = ["CartPole-v1"]
    try:
        gym.make("InvertedPendulum-v5").close()
        peers.append("InvertedPendulum-v5")
    except Exception as exc:  # noqa: BLE001
        print(f"InvertedPendulum-v5 skipped: {exc}", file=sys.stderr)
    time_fluidgrip(200)  # compile / warm caches
    for p in peers:
        time_peer(p, 2000)
    res = {"FluidGrip-v0": []} | {p: [] for p in peers}
    for _ in range(args.rounds):
        res["FluidGrip-v0"].append(time_fluidgrip(700))
        for p in peers:
            res[p].append(time_peer(p, 20000))
    med = {k: statistics.median(v) for k, v in res.items()}
    from baselines.evaluate import evaluate

    evaluate(["petri-net", "no-coordination"], [1])  # warm
    t0 = time.perf_counter()
    evaluate(["petri-net", "no-coordination"], [1, 2, 3, 4, 5, 6])
    paper = time.perf_counter() - t0
    out = {
        "command": "python scripts/bench_speed.py " + " ".join(argv or sys.argv[1:]),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}",
        "median_step_us": {k: v * 1e6 for k, v in med.items()},
        "ratio_to": {p: med["FluidGrip-v0"] / med[p] for p in peers},
        "paper_evaluation_12_runs_s": paper,
    }
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "speed.json"), "w") as fh:
        json.dump(out, fh, indent=2)
    lines = [f"Command: `{out['command'].strip()}`", "", f"Machine: {out['machine']}", "",
             "| env | median step (us) | FluidGrip / env |", "|---|---|---|"]
    for k, v in out["median_step_us"].items():
        ratio = "" if k == "FluidGrip-v0" else f"{out['ratio_to'][k]:.1f}x"
        lines.append(f"| {k} | {v:.1f} | {ratio} |")
    lines += ["", f"Paper evaluation, 12 runs (6 scenarios x 2 baselines): {paper:.2f} s"]
    with open(os.path.join(args.out, "speed.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
