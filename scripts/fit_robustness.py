"""Calibrate FluidGrip-v7's controller gains on a neighbourhood, not a point (the controller
issue): an optuna search whose score is the worst case over the +-10 % stencil of the gains.

    python scripts/fit_robustness.py [--trials 600] [--workers 2] [--objects 60] \
        [--around 0.4] [--storage runs/fit/robustness.log] [--out DIR]

Every trial is v7's structure (`versions.V7_CHANGES`) with the controller gains of SPACE, each
searched within --around of v7's value (global: the same for every scenario and policy). Its
figures, on objects and seeds that no benchmark uses (reset seeds 5000.., noise-free):
- the stencil: the trial itself and each of its positive gains x0.9 and x1.1 alone, and
  --combinations random +-10 % combinations of every gain (`robustness.stencil`): the share of
  them on which every hard claim holds with the model's and with ideal detection, and the
  least entries;
- at the trial itself: the Petri net's success on --objects random objects with the plan made
  for the planned and for the true object, the plan's with the true plan, and the least success
  of the four perturbed-reference channels.
Maximised: 100 x the stencil's share with the claims - 20 x the mean shortfall from them over
the stencil (`shortfall`: smooth, so that the search sees how near a claim is) + min(entries, 66)
- 3 max(0, 60 - entries)
+ 50 (true-plan success + planned success + least perturbed-reference success) + 20 x the plan's
true-plan success - 50 x max(0, planned - true-plan success). The report lists the best trials;
score them on other objects with scripts/bench_robustness.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from fluidgrip_env.baselines import robustness as R
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.baselines.trials import run_remaining
from fluidgrip_env.versions import V7_CHANGES, with_changes

# the searched gains (ControllerParams fields), each within --around of v7's value
SPACE = ("angle_tolerance", "free_flow_gain", "position_flow_gain", "position_keep_open",
         "flow_gain", "keep_open", "integral_gain", "position_integral_gain", "reverse_ratio",
         "torque_weight", "torque_tolerance", "torque_tolerance_rel", "torque_volume",
         "position_torque_limit", "torque_overshoot", "valve_min_duty")
# with --pads: the finger pads' friction and stiffness too (ContactParams; the plant's, not the
# controller's: the stencil does not perturb them), each within --around of v7's value
PADS = ("pad_friction", "pad_stiffness")
SEEDS = 5000  # the search's objects: reset seeds SEEDS..
COMBINATION_SEED = 11  # the search's random combinations (the benchmark's seed is another)


def base():
    return with_changes(V7_CHANGES)


def params_of(values: dict):
    """v7 with the trial's gains and pads (factors on v7's values)."""
    p = base()
    pads = {k: getattr(p.contact, k) * values[k] for k in PADS if k in values}
    p = dataclasses.replace(p, contact=dataclasses.replace(p.contact, **pads))
    return R.scaled(p, {k: v for k, v in values.items() if k not in PADS})


def figures(values: dict, objects: int, combinations: int = 0) -> dict:
    try:
        p = params_of(values)
    except ValueError as e:
        return {"error": str(e)}
    points = [("nominal", {})] + [(label, f) for label, f in R.stencil(
        p, R.Sets(combinations=combinations, combination_seed=COMBINATION_SEED))]
    held = 0
    entries = []
    margin = 0.0
    for _, f in points:
        try:
            q = R.scaled(p, f)
            a, b = R.paper(q), R.paper(q, detection="ideal")
        except ValueError:
            entries.append(0)
            margin += 10.0
            continue
        held += not a["broken"] and not b["broken"]
        entries.append(a["entries"])
        margin += shortfall(a["_records"]) + shortfall(b["_records"])
    seeds = range(SEEDS, SEEDS + objects)
    pn, pn_true = R.success(p, seeds), R.success(p, seeds, true_plan=True)
    nc_true = R.success(p, seeds, "no-coordination", true_plan=True)
    perturbed = min(float(R.success(p, seeds, perturb=c).mean()) for c in R.CHANNELS)
    return {"held": held / len(points), "points": len(points), "entries_min": min(entries),
            "shortfall": margin / len(points),
            "entries": entries[0], "success": float(pn.mean()),
            "true_plan": float(pn_true.mean()), "nc_true_plan": float(nc_true.mean()),
            "perturbed_min": perturbed}


def shortfall(records) -> float:
    """How far the records are from the hard claims, smoothly: per scenario the relative
    excess of LC's Q_e over no-LC's and of LC's n_uV over no-LC's (0 where the claim holds),
    plus 1 for every broken claim (the phase claims count only so)."""
    by = {(r["policy"], r["scenario"]): r for r in records}
    out = float(len(R.broken_claims(records)))
    for s in range(1, 7):
        lc, nc = by[(R.POLICIES[0], s)], by[(R.POLICIES[1], s)]
        out += max(0.0, lc["q_e"] / nc["q_e"] - 1.0) + max(0.0, lc["n_uv"] / nc["n_uv"] - 1.0)
    return out


def score(f: dict) -> float:
    if "error" in f:
        return -1e3
    e = f["entries_min"]
    return (100.0 * f["held"] - 20.0 * f["shortfall"] + min(e, 66) - 3.0 * max(0, 60 - e)
            + 50.0 * (f["true_plan"] + f["success"] + f["perturbed_min"])
            + 20.0 * f["nc_true_plan"] - 50.0 * max(0.0, f["success"] - f["true_plan"]))


def space(args) -> tuple:
    return SPACE + (PADS if args.pads else ())


def _study(storage: str, seed: int, around: float, pads: bool = False, combinations: int = 0):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        study_name=f"fit_robustness_v7_around{around:g}" + ("_pads" if pads else "")
        + (f"_comb{combinations}" if combinations else ""),
        storage=JournalStorage(JournalFileBackend(storage)), direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=30), load_if_exists=True)


def _worker(args, seed: int, n: int) -> None:
    import numba

    numba.set_num_threads(1)

    def objective(trial):
        values = {g: trial.suggest_float(g, 1.0 - args.around, 1.0 + args.around)
                  for g in space(args)}
        f = figures(values, args.objects, args.combinations)
        for k, v in f.items():
            trial.set_user_attr(k, v)
        return score(f)

    study = _study(args.storage, seed, args.around, args.pads, args.combinations)
    study.optimize(objective, n_trials=n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=600, help="in all, over the workers")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--objects", type=int, default=60)
    ap.add_argument("--around", type=float, default=0.4,
                    help="each gain within this fraction of v7's value (0.05..0.9)")
    ap.add_argument("--combinations", type=int, default=0,
                    help="random +-10 %% combinations of every gain added to the stencil")
    ap.add_argument("--pads", action="store_true",
                    help="search the finger pads' friction and stiffness too")
    ap.add_argument("--storage", default="runs/fit/robustness.log")
    ap.add_argument("--out", help="folder of the report (default: a new temporary one; "
                                  "benchmarks/fit holds the committed ones)")
    args = ap.parse_args()
    for name, lo, hi in (("trials", 0, 100000), ("workers", 1, 64), ("objects", 2, 100000),
                         ("combinations", 0, 100)):
        v = getattr(args, name)
        if not lo <= v <= hi:
            sys.exit(f"error: --{name} must be in {lo}..{hi}, got {v}")
    if not 0.05 <= args.around <= 0.9:
        sys.exit(f"error: --around must be in 0.05..0.9, got {args.around}")
    args.out = out_or_temporary(args.out, "fit_robustness")
    Path(args.storage).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    study = _study(args.storage, 0, args.around, args.pads, args.combinations)
    if not study.trials:
        study.enqueue_trial({g: 1.0 for g in space(args)})  # v7's own values first
    try:
        run_remaining(study, args.trials, args.workers, _worker, lambda i, n: (args, i, n))
    except RuntimeError as e:
        sys.exit(f"error: {e}")
    report(_study(args.storage, 0, args.around, args.pads, args.combinations), args,
           time.perf_counter() - t0)


def report(study, args, wall: float) -> None:
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = sorted(done, key=lambda t: -t.value)[:10]
    cmd = "python scripts/fit_robustness.py " + " ".join(sys.argv[1:])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [{"trial": t.number, "score": t.value, "factors": t.params, **t.user_attrs}
            for t in best]
    (out / "fit_robustness.json").write_text(json.dumps(
        {"command": cmd.strip(), "wall_s": wall, "trials": len(done), "objects": args.objects,
         "around": args.around, "best": rows}, indent=2) + "\n")
    head = ("| trial | score | stencil with the claims | entries (least) | success | true plan "
            "| plan, true plan | perturbed (least) | " + " | ".join(space(args)) + " |")
    lines = [f"Command: `{cmd.strip()}` ({wall:.0f} s this call; {len(done)} trials in the "
             "journal). Factors on v7's structure values; objects are reset seeds "
             f"{SEEDS}-{SEEDS + args.objects - 1}.", "", head,
             "|---" * (8 + len(space(args))) + "|"]
    for r in rows:
        if "error" in r:
            continue
        lines.append(f"| {r['trial']} | {r['score']:.1f} | {r['held']:.2f} of {r['points']} | "
                     f"{r['entries']} ({r['entries_min']}) | {r['success']:.3f} | "
                     f"{r['true_plan']:.3f} | {r['nc_true_plan']:.3f} | "
                     f"{r['perturbed_min']:.3f} | "
                     + " | ".join(f"{r['factors'][g]:.3f}" for g in space(args)) + " |")
    (out / "fit_robustness.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
