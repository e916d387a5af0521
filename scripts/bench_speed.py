"""Env-step speed of the latest id against peers run in the same process.

    python scripts/bench_speed.py [--rounds 7] [--out benchmarks] [--skip-ppo] [--ppo-rounds 3]
        [--vector-envs 64]

Actions are precomputed (the plan, as the uncoordinated baseline sends it); envs are reset at
episode end, as in training. Peers: CartPole-v1 always, InvertedPendulum-v5 where MuJoCo is
installed (`pip install "gymnasium[mujoco]"`). Rounds alternate between envs and the medians are
compared, because this machine is shared and noisy. Also times the paper evaluation (12 runs),
import + gym.make + first step in a fresh interpreter (numba cache warm, and cold: an empty cache
directory; the env with the kernels compiled ahead of time at install, and with numba's JIT
only, FLUIDGRIP_JIT=1) beside the same for CartPole-v1, SB3 PPO's env-steps/s on the env
against CartPole-v1 (SB3 defaults, 4 envs in DummyVecEnv, one torch thread), the native vector
env (on all of numba's threads, and on one) against SyncVectorEnv at 64 envs, and the
resident-memory growth of one env over 1e5 steps.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import gymnasium as gym
import numba
import numpy as np

import fluidgrip_env
from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
from fluidgrip_env.baselines.specs import SCRIPTED
from fluidgrip_env.compiled import aot

ENV_ID = fluidgrip_env.LATEST


def time_fluidgrip(steps: int, env=None) -> float:
    env = env or gym.make(ENV_ID, scenario=1)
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


STARTUP = """
import gymnasium as gym
{imp}
env = gym.make("{env_id}")
env.reset(seed=0)
env.step(env.action_space.sample())
"""


def startup_s(env_id: str, cold: bool, jit: bool = False) -> float:
    """Wall time of import + make + reset + first step, seen from the parent (fresh process).
    cold: an empty numba cache; jit: FLUIDGRIP_JIT=1, numba's JIT instead of the kernels
    compiled ahead of time at install (fluidgrip_env/compiled/aot.py)."""
    import subprocess
    import tempfile

    imp = "import fluidgrip_env" if env_id.startswith("FluidGrip") else ""
    envv = dict(os.environ)
    envv["FLUIDGRIP_JIT"] = "1" if jit else "0"
    tmp = None
    if cold:
        tmp = tempfile.mkdtemp()
        envv["NUMBA_CACHE_DIR"] = tmp
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", STARTUP.format(imp=imp, env_id=env_id)], check=True,
                   env=envv, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    if tmp:
        import shutil

        shutil.rmtree(tmp)
    return wall


def ppo_steps_per_s(env_id: str, steps: int) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(env_id, n_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, device="cpu", seed=0, verbose=0)
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def vector_step_us(mode: str, n: int, steps: int) -> float:
    """Per env-step time of gym.make_vec with `mode` ("sync", "vector_entry_point": the native
    env on all of numba's threads, or "vector_entry_point/1": on one): random objects, the same
    precomputed uniform actions for all, autoreset as it comes."""
    kw = ({} if mode == "sync" else
          {"num_threads": 1 if mode.endswith("/1") else numba.config.NUMBA_NUM_THREADS})
    env = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode=mode.split("/")[0],
                       scenario="random", **kw)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, *env.action_space.shape))
    acts = acts.astype(np.float32)
    env.step(acts[0])
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    env.close()
    return (time.perf_counter() - t0) / (steps * n)


def memory_growth_mb(steps: int) -> float:
    from fluidgrip_env.diagnostics import resident_memory_kib as rss_kib

    env = gym.make(ENV_ID, scenario=1)  # one env throughout
    time_fluidgrip(20000, env)  # warm-up: allocator pools, caches
    before = rss_kib()
    time_fluidgrip(steps, env)
    return (rss_kib() - before) / 1024.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    ap.add_argument("--skip-ppo", action="store_true", help="no PPO throughput (needs SB3)")
    ap.add_argument("--ppo-steps", type=int, default=16384)
    ap.add_argument("--ppo-rounds", type=int, default=3)
    ap.add_argument("--memory-steps", type=int, default=100000)
    ap.add_argument("--vector-envs", type=int, default=64)
    args = ap.parse_args(argv)
    args.out = out_or_temporary(args.out, "bench_speed")
    peers = ["CartPole-v1"]
    try:
        gym.make("InvertedPendulum-v5").close()
        peers.append("InvertedPendulum-v5")
    except Exception as exc:  # noqa: BLE001
        print(f"InvertedPendulum-v5 skipped: {exc}", file=sys.stderr)
    time_fluidgrip(200)  # compile / warm caches
    for p in peers:
        time_peer(p, 2000)
    res = {ENV_ID: []} | {p: [] for p in peers}
    for _ in range(args.rounds):
        res[ENV_ID].append(time_fluidgrip(700))
        for p in peers:
            res[p].append(time_peer(p, 20000))
    med = {k: statistics.median(v) for k, v in res.items()}
    from fluidgrip_env.baselines.evaluate import evaluate

    evaluate(list(SCRIPTED), [1])  # warm
    t0 = time.perf_counter()
    evaluate(list(SCRIPTED), [1, 2, 3, 4, 5, 6])
    paper = time.perf_counter() - t0
    starters = {ENV_ID: (ENV_ID, False), "CartPole-v1": ("CartPole-v1", False),
                f"{ENV_ID}, JIT only": (ENV_ID, True)}
    start = {f"{name} {kind}": statistics.median(startup_s(e, kind == "cold", jit)
                                                 for _ in range(3))
             for name, (e, jit) in starters.items() for kind in ("warm", "cold")}
    ppo, ppo_runs = {}, {}
    if not args.skip_ppo:
        # alternating, best of each: one PPO run is ~7 s, and on this shared host a single
        # slow run moved the ratio by up to 0.1 where the env's share of a PPO step is ~6 %
        for _ in range(args.ppo_rounds):
            for e in (ENV_ID, "CartPole-v1"):
                ppo_runs.setdefault(e, []).append(ppo_steps_per_s(e, args.ppo_steps))
        ppo = {e: max(v) for e, v in ppo_runs.items()}
    vec = {"sync": [], "vector_entry_point": [], "vector_entry_point/1": []}
    for _ in range(3):
        for mode in vec:
            vec[mode].append(vector_step_us(mode, args.vector_envs, 140))
    vec = {m: statistics.median(v) * 1e6 for m, v in vec.items()}
    mem = memory_growth_mb(args.memory_steps)
    out = {
        "command": "python scripts/bench_speed.py " + " ".join(argv or sys.argv[1:]),
        "env_id": ENV_ID,
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}",
        "ahead_of_time_kernels": aot.compiled_module() is not None,
        "median_step_us": {k: v * 1e6 for k, v in med.items()},
        "ratio_to": {p: med[ENV_ID] / med[p] for p in peers},
        "paper_evaluation_12_runs_s": paper,
        "startup_s": start,
        "ppo_env_steps_per_s": ppo,
        "ppo_env_steps_per_s_runs": ppo_runs,
        "ppo_ratio_fluidgrip_to_cartpole": (ppo[ENV_ID] / ppo["CartPole-v1"]
                                            if ppo else None),
        "memory_growth_mb": {"steps": args.memory_steps, "growth": mem},
        "vector_env_us_per_env_step": {
            "num_envs": args.vector_envs, "threads": numba.config.NUMBA_NUM_THREADS, **vec,
            "speedup": vec["sync"] / vec["vector_entry_point"],
            "speedup_one_thread": vec["sync"] / vec["vector_entry_point/1"]},
    }
    lines = [f"Command: `{out['command'].strip()}`", "", f"Machine: {out['machine']}", "",
             "| env | median step (us) | FluidGrip / env |", "|---|---|---|"]
    for k, v in out["median_step_us"].items():
        ratio = "" if k == ENV_ID else f"{out['ratio_to'][k]:.1f}x"
        lines.append(f"| {k} | {v:.1f} | {ratio} |")
    lines += ["", f"Paper evaluation, 12 runs (6 scenarios x 2 baselines): {paper:.2f} s", "",
              "Import + gym.make + reset + first step, fresh interpreter (median of 3, s). "
              f"{ENV_ID} steps with the kernels compiled ahead of time at install "
              f"(built and current here: {out['ahead_of_time_kernels']}); "
              "'JIT only' sets FLUIDGRIP_JIT=1:", "",
              "| env | numba cache warm | cold (empty numba cache) |", "|---|---|---|"]
    for e in starters:
        lines.append(f"| {e} | {start[e + ' warm']:.2f} | {start[e + ' cold']:.2f} |")
    if ppo:
        lines += ["", f"SB3 PPO (defaults, 4 envs, DummyVecEnv, 1 torch thread, best of "
                      f"{args.ppo_rounds} x {args.ppo_steps} steps, alternating): "
                      f"{ENV_ID} {ppo[ENV_ID]:.0f} "
                      f"env-steps/s, CartPole-v1 {ppo['CartPole-v1']:.0f}; ratio "
                      f"{out['ppo_ratio_fluidgrip_to_cartpole']:.2f}"]
    v = out["vector_env_us_per_env_step"]
    lines += ["", f"gym.make_vec, {args.vector_envs} envs, random objects and actions, 3 x 140 "
                  f"steps (median, us per env-step): native FluidGripVectorEnv "
                  f"{vec['vector_entry_point']:.1f} on {v['threads']} threads and "
                  f"{vec['vector_entry_point/1']:.1f} on one (the default), SyncVectorEnv "
                  f"{vec['sync']:.1f}; "
                  f"speed-up {v['speedup']:.2f}x ({v['speedup_one_thread']:.2f}x on one thread)"]
    lines += ["", f"Resident memory growth of one env over {args.memory_steps} steps (after 2e4 "
                  f"warm-up steps): {mem:+.2f} MB"]
    write_report(args.out, "speed", out, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
