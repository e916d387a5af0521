"""Controller candidates against the controller issue's yardsticks (issue 31).

    python scripts/bench_candidates.py [--candidates benchmarks/candidates/changes.json] \
        [--seeds 20] [--seed0 6] [--objects 400] [--object0 100] [--true-plan-objects 200] \
        [--workers 2] [--out DIR]

A candidate is a set of GripperParams changes, "group.field": value in SI units (a list for a
tuple), on top of the defaults (FluidGrip-v4's parameters). The registered ids come first
(`versions.CHANGES`: "v4" changes nothing, then "v5", "v6"); the file's candidates follow.
Per candidate:
- the Table III/IV entries per kind (`metrics.yardsticks`) and whether every hard claim holds,
  noise-free and with ideal detection (seed 0);
- under the documented sensor noise, over the reset seeds seed0 .. seed0 + seeds - 1: the seeds
  on which every hard claim holds, and on which the phase claims hold; per scenario the mean
  and the paired 95 % CI of Q_e with coordination minus without it, the seeds on which it is
  negative, and the mean difference of n_uV;
- the success of both baselines on the random objects object0 .. object0 + objects - 1, and
  the Petri net's against the first candidate's and the latest id's on the same objects
  (exact McNemar);
- the Petri net's success with the plan made for the true object (baselines/ceiling.py) on the
  ceiling's objects (`fluidgrip benchmark`'s held-out ones, from 2000000), against the latest
  id's on the same objects.
The defaults of --seed0 and --object0 leave out the noise seeds 0-5 and the objects 0-149 that a
search may have fitted on. candidates.json and candidates.md, with the command, go to --out
(default: a new temporary folder).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

from fluidgrip_env import metrics
from fluidgrip_env.baselines.benchmark import BENCH_SEED
from fluidgrip_env.baselines.ceiling import true_plan_wins
from fluidgrip_env.baselines.evaluate import evaluate, make_env, make_policy, run_episode
from fluidgrip_env.baselines.paired import mcnemar
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.versions import CHANGES, LATEST, with_changes

POLICIES = (metrics.LC, metrics.NC)  # the paper's runs with and without coordination
LATEST_NAME = LATEST.split("-")[-1]  # a registered id's candidate name: "v6"
DEFAULT_FILE = Path(__file__).resolve().parent.parent / "benchmarks" / "candidates" / \
    "changes.json"


def _noisy(job):
    changes, seed = job
    recs = evaluate(POLICIES, range(1, 7), seed=seed,
                    env_kwargs={"params": with_changes(changes), "sensor_noise": True})
    by = {(r["policy"], r["scenario"]): r for r in recs}
    return {"hard": metrics.hard_claims_hold(recs),
            "phases": metrics.hard_claims_hold(recs, phases_only=True),
            "dq": [by[(POLICIES[0], s)]["q_e"] - by[(POLICIES[1], s)]["q_e"] for s in range(1, 7)],
            "duv": [by[(POLICIES[0], s)]["n_uv"] - by[(POLICIES[1], s)]["n_uv"]
                    for s in range(1, 7)]}


def _success(job):
    changes, policy, seeds = job
    env = make_env("random", params=with_changes(changes))
    pol = make_policy(policy, env)
    out = [bool(run_episode(env, pol, seed=s)[0]["is_success"]) for s in seeds]
    env.close()
    return out


def _true_plan(job):
    changes, seeds = job
    return true_plan_wins(seeds, params=with_changes(changes))


def figures(changes: dict, args, pool) -> dict:
    p = with_changes(changes)
    clean = evaluate(POLICIES, range(1, 7), env_kwargs={"params": p})
    ideal = evaluate(POLICIES, range(1, 7), env_kwargs={"params": p, "detection": "ideal"})
    y = metrics.yardsticks(clean)
    out = {"entries": metrics.paper_agreement(clean)[0],
           "kinds": {k: list(v) for k, v in y.kinds.items()}, "s2": list(y.s2),
           "dy_offset_cm": y.dy_offset_cm,
           "n_uv_ratios": {str(s): list(v) for s, v in y.n_uv_ratios.items()},
           "claims": metrics.hard_claims_hold(clean),
           "claims_ideal": metrics.hard_claims_hold(ideal)}
    noisy = pool.map(_noisy, [(changes, s) for s in range(args.seed0, args.seed0 + args.seeds)])
    dq = np.array([n["dq"] for n in noisy])
    duv = np.array([n["duv"] for n in noisy])
    half = 1.96 * dq.std(axis=0, ddof=1) / np.sqrt(len(dq)) if len(dq) > 1 else np.zeros(6)
    out["noise"] = {"claims": sum(n["hard"] for n in noisy),
                    "phase_claims": sum(n["phases"] for n in noisy),
                    "dq_mean": dq.mean(axis=0).tolist(),
                    "dq_ci": [[float(m - h), float(m + h)] for m, h in zip(dq.mean(axis=0), half,
                                                                           strict=True)],
                    "dq_negative": (dq < 0).sum(axis=0).tolist(),
                    "duv_mean": duv.mean(axis=0).tolist()}
    seeds = list(range(args.object0, args.object0 + args.objects))
    chunks = [seeds[i::args.workers] for i in range(args.workers)]
    out["success"], out["wins"] = {}, {}
    for policy in POLICIES:
        parts = pool.map(_success, [(changes, policy, c) for c in chunks])
        wins = dict(zip((s for c in chunks for s in c), (w for p in parts for w in p),
                        strict=True))
        out["wins"][policy] = [wins[s] for s in seeds]  # in object order
        out["success"][policy] = float(np.mean(out["wins"][policy]))
    seeds = list(range(BENCH_SEED, BENCH_SEED + args.true_plan_objects))
    chunks = [seeds[i::args.workers] for i in range(args.workers)]
    parts = pool.map(_true_plan, [(changes, c) for c in chunks])
    wins = dict(zip((s for c in chunks for s in c), (w for p in parts for w in p), strict=True))
    out["true_plan_wins"] = [wins[s] for s in seeds]  # in object order
    out["true_plan_success"] = float(np.mean(out["true_plan_wins"])) if seeds else None
    return out


def paired(results: dict, reference: str | None = None, true_plan: bool = False) -> dict:
    """Each other candidate's Petri net against the `reference` candidate's (default the first)
    on the same objects, planned or (`true_plan`) with the plan made for the true object
    (`paired.mcnemar`: the objects only it grasps, only the reference grasps, exact McNemar
    p)."""
    def wins(name):
        r = results[name]
        return [float(w) for w in (r["true_plan_wins"] if true_plan else r["wins"][POLICIES[0]])]

    reference = reference or next(iter(results))
    return {name: mcnemar(wins(name), wins(reference)) for name in results if name != reference}


def markdown(result: dict) -> str:
    a = result["args"]
    lines = [f"Command: `{result['command']}` (package {result['version']}, "
             f"{result['wall_s']:.0f} s)", "",
             f"Noise seeds {a['seed0']}-{a['seed0'] + a['seeds'] - 1}; random objects "
             f"{a['object0']}-{a['object0'] + a['objects'] - 1}" + (
                 f"; with the plan made for the true object, objects {a['true_plan_object0']}-"
                 f"{a['true_plan_object0'] + a['true_plan_objects'] - 1}"
                 if a.get("true_plan_objects") else "")
             + ". Entries per kind as the controller issue counts them (`metrics.yardsticks`).",
             "",
             "| candidate | entries | phases | Q_e | n_uV | n_uP | Δy | S2 | Δy offset cm | "
             "claims / ideal | noise: claims, phase claims | Petri net success | plan "
             "success | Petri net, true plan |", "|---" * 14 + "|"]
    for name, f in result["candidates"].items():
        k = f["kinds"]
        lines.append(
            f"| {name} | {f['entries']} | " + " | ".join(f"{k[x][0]}/{k[x][1]}" for x in (
                "phases", "Q_e", "n_uV", "n_uP", "dy")) + f" | {f['s2'][0]}/{f['s2'][1]} | "
            f"{f['dy_offset_cm']:+.2f} | {'yes' if f['claims'] else 'no'} / "
            f"{'yes' if f['claims_ideal'] else 'no'} | {f['noise']['claims']}, "
            f"{f['noise']['phase_claims']} of {a['seeds']} | "
            f"{f['success']['petri-net']:.3f} | {f['success']['no-coordination']:.3f} | "
            + ("-" if f.get("true_plan_success") is None else f"{f['true_plan_success']:.3f}")
            + " |")
    lines += ["", "Under noise, per scenario S1-S6: Q_e with coordination minus without, mean "
              "[paired 95 % CI] (seeds with it negative); n_uV with minus without, mean.", ""]
    for name, f in result["candidates"].items():
        n = f["noise"]
        cells = "; ".join(f"S{s + 1} {m:+.2f} [{lo:+.2f}, {hi:+.2f}] ({neg}), n_uV {u:+.1f}"
                          for s, (m, (lo, hi), neg, u) in enumerate(zip(
                              n["dq_mean"], n["dq_ci"], n["dq_negative"], n["duv_mean"],
                              strict=True)))
        lines.append(f"- {name}: {cells}")
    names = list(result["candidates"])
    if len(names) > 1:
        lines += ["", f"The Petri net's success against {names[0]}'s on the same objects: the "
                  f"objects only the candidate grasps / only {names[0]} grasps, exact McNemar p.",
                  ""]
        lines += [f"- {n}: {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                  for n, v in result["paired"].items()]
    for key, what in (("paired_latest", "with the planned object"),
                      ("paired_latest_true_plan", "with the plan made for the true object")):
        if result.get(key):
            lines += ["", f"The Petri net against {LATEST_NAME}'s on the same objects, {what}:",
                      ""]
            lines += [f"- {n}: {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                      for n, v in result[key].items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", default=str(DEFAULT_FILE),
                    help="JSON file: {name: {\"group.field\": value}}")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--seed0", type=int, default=6)
    ap.add_argument("--objects", type=int, default=400)
    ap.add_argument("--object0", type=int, default=100)
    ap.add_argument("--true-plan-objects", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", help="folder of the results (default: a new temporary one; "
                                  "benchmarks/candidates holds the committed ones)")
    args = ap.parse_args(argv)
    for name, lo, hi in (("seeds", 2, 1000), ("seed0", 0, 10**6), ("objects", 1, 10**5),
                         ("object0", 0, 10**6), ("true_plan_objects", 0, 10**5),
                         ("workers", 1, 64)):
        if not lo <= getattr(args, name) <= hi:
            print(f"error: --{name} must be in {lo}..{hi}, got {getattr(args, name)}",
                  file=sys.stderr)
            return 2
    try:
        candidates = ({env_id.split("-")[-1]: c for env_id, c in CHANGES.items()}
                      | json.loads(Path(args.candidates).read_text()))
        for changes in candidates.values():
            with_changes(changes)
    except (OSError, ValueError, TypeError, AttributeError) as e:
        print(f"error: --candidates {args.candidates}: {e}", file=sys.stderr)
        return 2
    args.out = out_or_temporary(args.out, "bench_candidates")
    t0 = time.perf_counter()
    with mp.get_context("fork").Pool(args.workers) as pool:
        results = {name: figures(changes, args, pool) for name, changes in candidates.items()}
    import fluidgrip_env

    cmd = "python scripts/bench_candidates.py " + " ".join(sys.argv[1:] if argv is None
                                                            else argv)
    result = {"command": cmd.strip(), "version": fluidgrip_env.__version__,
              "wall_s": time.perf_counter() - t0,
              "args": {**{k: getattr(args, k) for k in ("seeds", "seed0", "objects", "object0",
                                                        "true_plan_objects")},
                       "true_plan_object0": BENCH_SEED},
              "changes": candidates, "candidates": results, "latest": LATEST_NAME,
              "paired": paired(results),
              "paired_latest": paired(results, LATEST_NAME),
              "paired_latest_true_plan": (paired(results, LATEST_NAME, True)
                                          if args.true_plan_objects else {})}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "candidates.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "candidates.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
