"""Score every checkpoint of training runs on the benchmark's held-out objects: how a run's
success, Q_e and object movement evolve with its budget (a learning curve measured on the same
200 objects as `fluidgrip benchmark`, where the training's own evaluations use 5).

    python scripts/eval_checkpoints.py RUN [RUN ...] [--heldout 200] [--final-only]
                                       [--out benchmarks/learned]

Writes <out>/checkpoints.{json,md} with the command; `--final-only` scores each run's final
model alone. Each row says how its run was trained (train.json).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

from fluidgrip_env import LATEST
from fluidgrip_env.baselines.benchmark import flatten, heldout_objects
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
from fluidgrip_env.baselines.specs import checkpoint_steps

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
METRICS = ("success", "q_e", "movement_cm", "n_uv", "n_up", "return")


def models_of(run: str) -> list[tuple[int, str]]:
    """(env-steps, model path) of a run's checkpoints, the last one replaced by the final
    model (the same weights; its normalisation statistics are those at the end of training)."""
    found = {}
    for p in glob.glob(os.path.join(run, "checkpoints", "model_*_steps.zip")):
        found[checkpoint_steps(p)] = p
    with open(os.path.join(run, "train.json")) as fh:
        found[int(json.load(fh)["timesteps"])] = os.path.join(run, "model.zip")
    return sorted(found.items())


def env_of(run: str) -> str:
    """The env id the run was trained on (its train.json), which its models are scored on."""
    with open(os.path.join(run, "train.json")) as fh:
        return json.load(fh).get("env_id", LATEST)


def trained_with(run: str) -> str:
    """The run's training settings that the benchmark's runs vary, from its train.json."""
    with open(os.path.join(run, "train.json")) as fh:
        meta = json.load(fh)
    hp = meta.get("hyperparams", {})
    parts = [f"{meta['algo']} {meta['action_mode']}",
             f"lr {hp.get('learning_rate')}",
             f"{meta.get('n_envs')}x{hp.get('n_steps')} steps/update",
             f"{hp.get('n_epochs')} epochs"]
    if meta.get("residual_scale") is not None:
        parts.append(f"scale {meta['residual_scale']}")
    if (meta.get("frame_stack") or 1) > 1:
        parts.append(f"{meta['frame_stack']} frames")
    for k, v in sorted((meta.get("env_kwargs") or {}).get("reward_weights", {}).items()):
        parts.append(f"reward {k} {v}")
    return ", ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--heldout", type=int, default=200)
    ap.add_argument("--final-only", action="store_true", help="score the final models only")
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks/learned holds the committed ones)")
    args = ap.parse_args()
    args.out = out_or_temporary(args.out, "eval_checkpoints")
    for run in args.runs:
        if not os.path.isfile(os.path.join(run, "train.json")):
            sys.exit(f"error: {run} is no finished run of `fluidgrip train` (no train.json)")
    os.makedirs(args.out, exist_ok=True)
    objs = heldout_objects(args.heldout)
    rows = []
    for run in args.runs:
        models = models_of(run)
        for steps, path in models[-1:] if args.final_only else models:
            recs = [flatten(r, "", "", "heldout")
                    for r in evaluate([path], objs, env_id=env_of(run))]
            row = {"run": os.path.basename(os.path.normpath(run)), "steps": steps,
                   "trained_with": trained_with(run)}
            row.update({m: float(np.nanmean([r[m] for r in recs])) for m in METRICS})
            rows.append(row)
            print(row, flush=True)
    cmd = "python scripts/eval_checkpoints.py " + " ".join(sys.argv[1:])
    lines = [f"Command: `{cmd}`", "",
             f"Each run's checkpoints on the {args.heldout} held-out objects of `fluidgrip "
             "benchmark` (means over the objects).", "",
             "| run | trained with | env-steps | success | Q_e | movement cm | n_uV | n_uP | "
             "return |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['run']} | {r['trained_with']} | {r['steps']:,} | "
                     f"{r['success']:.3f} | {r['q_e']:.2f} | "
                     f"{r['movement_cm']:.3f} | {r['n_uv']:.1f} | {r['n_up']:.1f} | "
                     f"{r['return']:.2f} |")
    write_report(args.out, "checkpoints", {"command": cmd, "heldout": args.heldout,
                                            "rows": rows}, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
