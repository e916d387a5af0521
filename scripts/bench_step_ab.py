"""One env step of this checkout against an earlier one, interleaved in fresh processes.

    git worktree add /tmp/base <commit> && (cd /tmp/base && python -m fluidgrip_env.compiled.build)
    python scripts/bench_step_ab.py --base /tmp/base [--pairs 3] [--out benchmarks]

Each process times the plan's actions over 15 rounds of 40 episodes (after 20 to warm up) and
reports the median and the best round's time per step; the two checkouts alternate, so a load
on the shared machine falls on both. Writes benchmarks/step_ab.{json,md} with the command.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TIMER = r"""
import sys, time, warnings
import numpy as np
warnings.simplefilter("error", UserWarning)  # an AOT mismatch (JIT fallback) must not pass
from fluidgrip_env import FluidGripEnv
arg = sys.argv[1]
env = FluidGripEnv(scenario=arg if arg == "random" else int(arg))
env.reset(seed=0)
acts = [env.reference_to_action(env.plan.phi[k][env.part_joints],
                                env.plan.torque[k][env.part_joints]) for k in range(env.k_max)]
def episode(seed):
    env.reset(seed=seed)
    for a in acts:
        env.step(a)
for i in range(20):
    episode(i)
rounds = []
for _ in range(15):
    t0 = time.perf_counter()
    for i in range(40):
        episode(i)
    rounds.append((time.perf_counter() - t0) / (40 * len(acts)))
print(float(np.median(rounds)) * 1e6, min(rounds) * 1e6)
"""


def time_step(path: str, scenario: str) -> tuple[float, float]:
    env = {**os.environ, "PYTHONPATH": path}
    out = subprocess.run([sys.executable, "-c", TIMER, scenario], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--base", required=True, help="checkout of the earlier commit, built")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)  # before the timing, so that its results have a place
    rows = []
    for scenario in ("1", "5", "random"):
        for _ in range(args.pairs):
            base, new = time_step(args.base, scenario), time_step(ROOT, scenario)
            rows.append({"scenario": scenario, "base_median_us": base[0], "base_best_us": base[1],
                         "new_median_us": new[0], "new_best_us": new[1],
                         "ratio_best": new[1] / base[1]})
    ratios = sorted(r["ratio_best"] for r in rows)
    result = {"command": "python scripts/bench_step_ab.py " + " ".join(sys.argv[1:]),
              "rows": rows, "ratio_best_median": ratios[len(ratios) // 2],
              "ratio_best_range": [ratios[0], ratios[-1]]}
    with open(os.path.join(args.out, "step_ab.json"), "w") as fh:
        json.dump(result, fh, indent=2)
    lines = [f"Command: `{result['command']}` (base: the checkout before this change)", "",
             "| scenario | base µs/step (median, best) | new µs/step (median, best) | new/base "
             "(best) |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['base_median_us']:.2f}, {r['base_best_us']:.2f} | "
                     f"{r['new_median_us']:.2f}, {r['new_best_us']:.2f} | "
                     f"{r['ratio_best']:.3f} |")
    lines += ["", f"new/base, best rounds: median {result['ratio_best_median']:.3f}, range "
              f"{ratios[0]:.3f}-{ratios[-1]:.3f}"]
    with open(os.path.join(args.out, "step_ab.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
