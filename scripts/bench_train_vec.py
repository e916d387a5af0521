"""PPO's training throughput on the native vector env against SB3's DummyVecEnv.

    python scripts/bench_train_vec.py [--pairs 3] [--timesteps 32768] [--modes residual phase] \
        [--out DIR]

For each action mode, `fluidgrip train --algo ppo --vec native` and `--vec dummy` with the
packaged hyperparameters (8 envs) in alternating fresh processes, `--pairs` times; each run's
wall time is train.json's (PPO's learn, its evaluations included). Both train the same weights
(tests/test_native_vec.py), so the ratio native / dummy is the cost of the env stack alone; the
median over the pairs is reported. train_vec.json and train_vec.md, with the command, go to
--out (default: a new temporary folder).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import fluidgrip_env
from fluidgrip_env.baselines.results_store import atomic_write, out_or_temporary


def wall(mode: str, vec: str, timesteps: int, work: str) -> float:
    out = os.path.join(work, f"{mode}-{vec}")
    cmd = [sys.executable, "-m", "fluidgrip_cli", "train", "--algo", "ppo", "--action-mode",
           mode, "--timesteps", str(timesteps), "--vec", vec, "--out", out, "--overwrite",
           "--no-progress"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(Path(out, "train.json").read_text())["wall_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3, help="alternating pairs a mode (1-20)")
    ap.add_argument("--timesteps", type=int, default=32768, help="env-steps a run (1-1e7)")
    ap.add_argument("--modes", nargs="+", default=["residual", "phase"],
                    choices=["reference", "phase", "residual"])
    ap.add_argument("--out", help="write train_vec.json and train_vec.md into this folder")
    args = ap.parse_args()
    if not 1 <= args.pairs <= 20:
        ap.error(f"--pairs must be in 1..20, got {args.pairs}")
    if not 1 <= args.timesteps <= 10**7:
        ap.error(f"--timesteps must be in 1..1e7, got {args.timesteps}")
    out = Path(out_or_temporary(args.out, "train-vec"))
    out.mkdir(parents=True, exist_ok=True)  # before any work
    rows = {}
    with tempfile.TemporaryDirectory() as work:
        for mode in args.modes:
            pairs = []
            for i in range(args.pairs):
                order = ("native", "dummy") if i % 2 == 0 else ("dummy", "native")
                w = {vec: wall(mode, vec, args.timesteps, work) for vec in order}
                pairs.append(w)
                print(mode, w, file=sys.stderr)
            rows[mode] = {"pairs": pairs, "ratio_median": statistics.median(
                p["native"] / p["dummy"] for p in pairs)}
    result = {"command": "python scripts/bench_train_vec.py " + " ".join(sys.argv[1:]),
              "version": fluidgrip_env.__version__, "env_id": fluidgrip_env.LATEST,
              "timesteps": args.timesteps,
              "n_envs": 8, "modes": rows}
    lines = [f"Command: `{result['command']}` (package {result['version']})", "",
             f"{result['env_id']}: PPO, {args.timesteps} env-steps on 8 envs, train.json's "
             "wall time, alternating fresh processes (s):", "",
             "| mode | native (per pair) | dummy (per pair) | native / dummy, median of pairs |",
             "|---|---|---|---|"]
    for mode, r in rows.items():
        walls = {vec: ", ".join(f"{p[vec]:.1f}" for p in r["pairs"]) for vec in ("native",
                                                                               "dummy")}
        lines.append(f"| {mode} | {walls['native']} | {walls['dummy']} | "
                     f"{r['ratio_median']:.3f} |")
    atomic_write(str(out / "train_vec.json"), json.dumps(result, indent=2) + "\n")
    atomic_write(str(out / "train_vec.md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
