"""What a DAgger clone of the Petri net needs to see: the phase mode with observation blocks hidden.

    python scripts/dagger_hidden.py [--hide phase previous_action] [--seeds 0 1 2] \
        [--objects 400] [--out DIR]

For each set of hidden blocks (zeroed in every observation; "" hides none) and each seed: a
PPO policy is fitted to the Petri net by DAgger (`baselines.dagger`, 4 rounds of 50 episodes, as
`fluidgrip train --dagger 4 --timesteps 0`) and scored on the held-out objects (env seeds from
`fluidgrip benchmark`'s 2000000), each paired with the Petri net on the same object (exact
McNemar, paired CI of ΔQ_e). The monitor's phase and the previous action carry the Petri net's
last decision; hiding them asks whether the clone can infer the phase from the contacts, the
time and the measured state alone. hidden.json and hidden.md, with the command, go to --out
(default: a new temporary folder).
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
from fluidgrip_env.baselines.benchmark import BENCH_SEED
from fluidgrip_env.baselines.paired import mcnemar, paired_ci
from fluidgrip_env.baselines.results_store import atomic_write, out_or_temporary

ROUNDS, EPISODES = 4, 50


class Hide(gym.ObservationWrapper):
    """The observation with `blocks` (`obs_slices` names) set to 0."""

    def __init__(self, env, blocks):
        super().__init__(env)
        sl = env.unwrapped.obs_slices
        self.idx = np.concatenate([np.arange(sl[b].start, sl[b].stop) for b in blocks]
                                  ).astype(np.int64) if blocks else np.zeros(0, np.int64)

    def observation(self, obs):
        obs = obs.copy()
        obs[self.idx] = 0.0
        return obs


def clone(blocks, seed: int):
    """A DAgger clone behind `blocks` hidden; returns (model, VecNormalize, dagger's record)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from fluidgrip_env.baselines.dagger import dagger, expert_for
    from fluidgrip_env.baselines.train import make_env

    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env(lambda: Hide(make_env({}, "phase"), blocks), n_envs=8,
                                     seed=seed), norm_obs=True, norm_reward=False)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu")
    # the Petri net reads the contacts and the time, which no hidden set here includes
    record = dagger(model, venv, expert_for(make_env({}, "reference").unwrapped, "phase"),
                    ROUNDS, EPISODES, seed)
    return model, venv, record


def episodes(act, env, seeds) -> list[dict]:
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        while True:
            obs, _, term, trunc, info = env.step(act(obs))
            if term or trunc:
                break
        out.append({"success": float(info["is_success"]), "q_e": info["q_e"]})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hide", nargs="+", default=["", "phase", "phase,previous_action"],
                    help="comma-separated observation blocks hidden together, one set an entry")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--objects", type=int, default=400, help="held-out objects (1-10000)")
    ap.add_argument("--out", help="write hidden.json and hidden.md into this folder")
    args = ap.parse_args()
    if not 1 <= args.objects <= 10000:
        ap.error(f"--objects must be in 1..10000, got {args.objects}")
    if any(not 0 <= s < 2**31 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        ap.error(f"--seeds must be distinct integers in [0, 2**31), got {args.seeds}")
    from fluidgrip_env.baselines.train import make_env
    from fluidgrip_env.policies import PetriNetPhases

    known = set(make_env({}, "phase").unwrapped.obs_slices)
    sets = [[b for b in h.split(",") if b] for h in args.hide]
    for s in sets:
        if not set(s) <= known or {"contact", "time"} & set(s):
            ap.error(f"--hide: blocks of {sorted(known - {'contact', 'time'})} (the Petri net "
                     f"reads contact and time), got {s}")
    out = out_or_temporary(args.out, "dagger-hidden")
    Path(out).mkdir(parents=True, exist_ok=True)  # before any work
    t0 = time.perf_counter()
    seeds = range(BENCH_SEED, BENCH_SEED + args.objects)
    env = make_env({}, "phase")
    expert = PetriNetPhases(env)
    ref = episodes(lambda o: expert.predict(o)[0], env, seeds)
    rows = []
    for blocks in sets:
        for seed in args.seeds:
            model, venv, rec = clone(blocks, seed)
            hidden = Hide(make_env({}, "phase"), blocks)
            mine = episodes(lambda o, m=model, v=venv: m.predict(v.normalize_obs(o),
                                                                 deterministic=True)[0],
                            hidden, seeds)
            test = mcnemar([r["success"] for r in mine], [r["success"] for r in ref])
            d, lo, hi, _ = paired_ci([r["q_e"] for r in mine], [r["q_e"] for r in ref])
            rows.append({"hidden": blocks, "seed": seed, "agreement": rec["agreement"],
                         "dagger_s": rec["wall_s"], "env_steps": rec["env_steps"],
                         "success": float(np.mean([r["success"] for r in mine])), **test,
                         "d_q_e": d, "d_q_e_lo": lo, "d_q_e_hi": hi})
            print(rows[-1], file=sys.stderr)
    result = {"command": "python scripts/dagger_hidden.py " + " ".join(sys.argv[1:]),
              "version": fluidgrip_env.__version__, "env_id": fluidgrip_env.LATEST,
              "objects": args.objects, "object0": BENCH_SEED, "rounds": ROUNDS,
              "episodes_per_round": EPISODES,
              "petri_net_success": float(np.mean([r["success"] for r in ref])),
              "rows": rows, "wall_s": time.perf_counter() - t0}
    lines = [f"Command: `{result['command']}` (package {result['version']}, "
             f"{result['wall_s']:.0f} s)", "",
             f"{result['env_id']}, {args.objects} held-out objects (env seeds from {BENCH_SEED});"
             f" the Petri net grasps {result['petri_net_success']:.3f} of them. DAgger, "
             f"{ROUNDS} rounds of {EPISODES} episodes after cloning; agreement: the share of "
             "the samples of the last round where the clone picks the Petri net's phases.", "",
             "| hidden | seed | agreement | DAgger s | success | only it / only the Petri net "
             "| McNemar p | ΔQ_e [95 % CI] |", "|---" * 8 + "|"]
    for r in rows:
        lines.append(f"| {', '.join(r['hidden']) or 'nothing'} | {r['seed']} | "
                     f"{r['agreement'][-1]:.4f} | {r['dagger_s']:.0f} | {r['success']:.3f} | "
                     f"{r['only']} / {r['only_reference']} | {r['p']:.2g} | "
                     f"{r['d_q_e']:+.3f} [{r['d_q_e_lo']:+.3f}, {r['d_q_e_hi']:+.3f}] |")
    atomic_write(str(Path(out) / "hidden.json"), json.dumps(result, indent=2) + "\n")
    atomic_write(str(Path(out) / "hidden.md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
