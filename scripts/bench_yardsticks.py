"""Do the yardsticks discriminate? Scripted and trivial policies on random objects.

    python scripts/bench_yardsticks.py --objects 400 [--out benchmarks]

Every policy runs on the same objects (`scenario="random"`, reset seeds 0 .. objects-1): the
Petri net, the uncoordinated plan, and trivial policies (uniform random actions, all 0, all -1,
all +1, bang-bang alternating -1/+1 every step). Per policy: success (`is_success`), phases
1, 3, 5 reached, mean Q_e, n_uV, n_uP, object movement and return. Also the fraction of objects
on which coordination (the Petri net) lowers Q_e and the object's movement against the plan.
yardsticks.json and yardsticks.md, with the command, go into --out (default: a temporary folder).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import fluidgrip_env
from fluidgrip_env.baselines.evaluate import make_policy
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.baselines.trivial import TRIVIAL

POLICIES = {
    "petri-net": lambda env: make_policy("petri-net", env),
    "no-coordination": lambda env: make_policy("no-coordination", env),
    **TRIVIAL,
}
KEYS = ("is_success", "phases_complete", "q_e", "n_uv", "n_up", "moved_cm", "return")


def episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    if hasattr(policy, "reset"):
        policy.reset(info)
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([False]), deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return {k: info[k] for k in KEYS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=400)
    ap.add_argument("--env", choices=fluidgrip_env.ENV_IDS, default=fluidgrip_env.LATEST)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args(argv)
    args.out = out_or_temporary(args.out, "bench_yardsticks")
    if args.objects < 1:
        print(f"error: --objects must be >= 1, got {args.objects}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    runs = {}
    for name, make in POLICIES.items():
        env = gym.make(args.env, scenario="random")
        policy = make(env)
        runs[name] = [episode(env, policy, s) for s in range(args.objects)]
        env.close()
    wall = time.perf_counter() - t0
    summary = {name: {k: float(np.mean([r[k] for r in rs])) for k in KEYS}
               for name, rs in runs.items()}
    lc, nc = runs["petri-net"], runs["no-coordination"]
    lowers = float(np.mean([a["q_e"] < b["q_e"] and a["moved_cm"] < b["moved_cm"]
                            for a, b in zip(lc, nc, strict=True)]))
    lowers_q = float(np.mean([a["q_e"] < b["q_e"] for a, b in zip(lc, nc, strict=True)]))
    lowers_m = float(np.mean([a["moved_cm"] < b["moved_cm"] for a, b in zip(lc, nc, strict=True)]))
    cmd = f"python scripts/bench_yardsticks.py --objects {args.objects} --env {args.env}"
    result = {"command": cmd, "env_id": args.env, "objects": args.objects, "wall_s": wall,
              "version": fluidgrip_env.__version__, "policies": summary,
              "coordination_lowers_q_e_and_movement": lowers,
              "coordination_lowers_q_e": lowers_q, "coordination_lowers_movement": lowers_m}
    (out / "yardsticks.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [f"Command: `{cmd}` (package {fluidgrip_env.__version__}, {wall:.0f} s)", "",
             f"{args.env}.", "",
             f"{args.objects} random objects (reset seeds 0-{args.objects - 1}), the same for "
             "every policy. Means over the objects.", "",
             "| policy | success | phases 1, 3, 5 | Q_e | n_uV | n_uP | moved cm | return |",
             "|---|---|---|---|---|---|---|---|"]
    for name, s in summary.items():
        lines.append(f"| {name} | {s['is_success']:.3f} | {s['phases_complete']:.3f} | "
                     f"{s['q_e']:.2f} | {s['n_uv']:.1f} | {s['n_up']:.1f} | "
                     f"{s['moved_cm']:.2f} | {s['return']:.2f} |")
    lines += ["", f"Coordination (Petri net) lowers Q_e and the object's movement against the "
              f"plan on {lowers:.3f} of the objects (Q_e alone {lowers_q:.3f}, movement alone "
              f"{lowers_m:.3f})."]
    (out / "yardsticks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
