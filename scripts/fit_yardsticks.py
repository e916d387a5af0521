"""How far do global gains around FluidGrip-v5's structure go towards the controller issue's
per-kind yardsticks, at the sample time the paper leaves open, without losing the grasp?
A one-objective optuna search (issue 31, item 3).

    python scripts/fit_yardsticks.py [--sample-time 0.1] [--trials 1500] [--workers 2] \
        [--objects 200] [--noise-seeds 6] [--pwm | --min-duty D] [--hold v5] [--free-motion] \
        [--around 0] [--true-plan-objects 0] [--storage runs/fit/yardsticks.log] [--out DIR]

Every trial is FluidGrip-v5's parameters (`versions.V5_CHANGES`: the posture hold, the open-valve
blanking, the conditional integral) at the sample time t_a, with the substeps scaled so that the
RK4 step stays v5's, and the values of SPACE (global: the same for every scenario and policy);
with --pwm, the valves' shortest pulse (ControllerParams.valve_min_duty; 1 is v5's on/off
valves, below 1 each open valve's duty is sized to its own joint) is searched too; with
--min-duty it is fixed at D; --hold replaces v5's posture hold (`torque`: every joint of a
touching finger holds a torque, as in the paper); with --free-motion the position loop of a finger
without detected contact has its own angle tolerance and flow gain, searched too.
Both baselines run the six Table II scenarios noise-free at seed 0, and with ideal detection.
A trial that keeps every hard claim both ways also runs the Petri net on `--objects` random
objects (reset seeds 0..objects-1), and both baselines under the documented sensor noise on the
reset seeds 0..noise_seeds-1, and, with --true-plan-objects, on that many of the ceiling's
objects (reset seeds 2000000..) with the plan made for the true object. Maximised:

    100 x success + 10 x (noise seeds with every hard claim) / noise_seeds + entries
    + (min(n_uV, 10) + min(n_uP, 10) + min(dy, 7) + 2 S2) / 2 - 5 max(0, |dy offset| - 0.2 cm)
    + 50 x true-plan success

the per-kind counts of `metrics.yardsticks`, capped at the issue's targets, so that a kind past
its target buys nothing; a trial that loses a hard claim scores 200 less. The search resumes
from --storage (optuna's journal file); the study's name holds t_a. The best trials, by success
among those with at least 60 entries and by entries among those with success >= 0.90 on the
objects, go to <out>/fit_yardsticks_ta<ms>ms.md and .json, with v5 itself at that t_a; score
them on noise seeds and objects that the search did not see with scripts/bench_candidates.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fluidgrip_env import metrics
from fluidgrip_env.baselines.benchmark import BENCH_SEED
from fluidgrip_env.baselines.ceiling import true_plan_wins
from fluidgrip_env.baselines.evaluate import evaluate, make_env, make_policy, run_episode
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.baselines.trials import run_remaining
from fluidgrip_env.params import DEG
from fluidgrip_env.versions import PARAMS, V5_CHANGES, V6_CHANGES, with_changes

POLICIES = (metrics.LC, metrics.NC)  # the paper's runs with and without coordination
# (trial name, GripperParams key, low, high, scale to SI or None: a factor on v5's pair, log)
SPACE = (
    ("angle_tolerance_deg", "controller.angle_tolerance", 1.0, 5.0, DEG, False),
    ("position_flow_gain", "controller.position_flow_gain", 0.3, 2.0, 1.0, False),
    ("position_keep_open", "controller.position_keep_open", 0.3, 1.5, 1.0, False),
    ("flow_gain", "controller.flow_gain", 0.4, 2.0, 1.0, False),
    ("keep_open", "controller.keep_open", 0.4, 1.5, 1.0, False),
    ("integral_gain", "controller.integral_gain", 0.0, 1.5, 1.0, False),
    ("position_integral_gain", "controller.position_integral_gain", 0.0, 5.0, 1.0, False),
    ("reverse_ratio", "controller.reverse_ratio", 1.0, 2.5, 1.0, False),
    ("torque_weight", "controller.torque_weight", 1.0, 3.0, 1.0, False),
    ("torque_tolerance_rel", "controller.torque_tolerance_rel", 0.1, 0.4, 1.0, False),
    ("position_torque_limit", "controller.position_torque_limit", 0.8, 2.5, 1.0, False),
    ("torque_overshoot_deg", "controller.torque_overshoot", 10.0, 40.0, DEG, False),
    ("on_torque_scale", "detection.on_torque", 0.7, 1.5, None, False),
    ("pad_stiffness", "contact.pad_stiffness", 100.0, 800.0, 1.0, True),
    ("pad_friction", "contact.pad_friction", 0.3, 1.0, 1.0, False),
)
# with --pwm (the value of v5 and v6: 1, no pulse width modulation)
PWM_SPACE = ("valve_min_duty", "controller.valve_min_duty", 0.0, 1.0, 1.0, False)
# with --free-motion: the position loop of a finger without detected contact on its own (v5 and
# v6 have none: their values are the ones in contact, FREE_OF)
FREE_SPACE = (("free_angle_tolerance_deg", "controller.free_angle_tolerance", 1.0, 5.0, DEG,
               False),
              ("free_flow_gain", "controller.free_flow_gain", 0.5, 2.0, 1.0, False))
FREE_OF = {"controller.free_angle_tolerance": "controller.angle_tolerance",
           "controller.free_flow_gain": "controller.position_flow_gain"}
TARGETS = {"n_uV": 10, "n_uP": 10, "dy": 7}  # the per-kind targets (of 12, 12, 10)


class Structure(NamedTuple):
    """What every trial of a study shares, and its name says: the sample time t_a (s), whether
    the valves' shortest pulse is searched (`pwm`) or fixed (`min_duty`), the hold (--hold),
    whether free motion has a position loop of its own (--free-motion), and how far around
    v6's values SPACE is searched (--around: a fraction; 0, SPACE's whole ranges)."""

    sample_time: float = 0.1
    pwm: bool = False
    min_duty: float | None = None
    hold: str = "v5"
    free: bool = False
    around: float = 0.0

    @property
    def name(self) -> str:
        """The study's name in the journal, also the stem of the report's files."""
        return (f"fit_yardsticks_ta{self.sample_time * 1e3:g}ms" + ("_pwm" if self.pwm else "")
                + ("" if self.min_duty is None else f"_duty{self.min_duty:g}")
                + ("" if self.hold == "v5" else "_hold-" + self.hold.replace(",", "-"))
                + ("_free" if self.free else "")
                + (f"_around{self.around:g}" if self.around else ""))

    @property
    def space(self) -> tuple:
        base = SPACE
        if self.around:  # each range cut to v6's value times 1 -+ around
            base = tuple((name, key, max(lo, v * (1 - self.around)), min(hi, v * (1 + self.around)),
                          scale, log)
                         for (name, key, lo, hi, scale, log), v in
                         ((s, _v6_value(s[1], s[4])) for s in SPACE))
        return base + ((PWM_SPACE,) if self.pwm else ()) + (FREE_SPACE if self.free else ())


def _v6_value(key: str, scale) -> float:
    """FluidGrip-v6's trial value of a SPACE entry (on_torque as its factor on v5's; a free
    loop's entry as the loop in contact)."""
    if scale is None:
        return V6_CHANGES[key][0] / V5_CHANGES[key][0]
    return V6_CHANGES.get(FREE_OF.get(key, key), 1.0) / scale


V5_STRUCTURE = Structure()  # v5's own: the on/off valves and the posture hold, at 0.1 s


def structure_of(args) -> Structure:
    return Structure(args.sample_time, args.pwm, args.min_duty, args.hold, args.free_motion,
                     args.around)


def v5_values(st: Structure = V5_STRUCTURE) -> dict:
    """The trial values of FluidGrip-v5's parameters."""
    return {name: 1.0 if scale is None else V5_CHANGES.get(FREE_OF.get(key, key), 1.0) / scale
            for name, key, _, _, scale, _ in st.space}


def v6_values(st: Structure = V5_STRUCTURE) -> dict:
    """The trial values of FluidGrip-v6's parameters (on_torque as its factor on v5's)."""
    return {name: _v6_value(key, scale) for name, key, _, _, scale, _ in st.space}


def changes_of(values: dict, st: Structure = V5_STRUCTURE) -> dict:
    """GripperParams changes of a trial: v5's, at st's sample time with v5's RK4 step, with
    st's valves and hold."""
    v5 = PARAMS["FluidGrip-v5"].sim
    out = {**V5_CHANGES, "sim.sample_time": st.sample_time,
           "sim.substeps": max(1, round(v5.substeps * st.sample_time / v5.sample_time))}
    if st.min_duty is not None:
        out["controller.valve_min_duty"] = st.min_duty
    if st.hold != "v5":
        out["plan.hold"] = None if st.hold == "torque" else tuple(st.hold.split(","))
    for name, key, _, _, scale, _ in st.space:
        out[key] = (tuple(values[name] * x for x in V5_CHANGES[key]) if scale is None
                    else values[name] * scale)
    return out


def figures(changes: dict, objects: int, noise_seeds: int, true_plan: int = 0) -> dict:
    """A configuration's per-kind counts and claims; where the claims hold, its success, the
    noise seeds (0..noise_seeds-1, the documented sensor noise) on which every hard claim
    holds, and the success on `true_plan` objects with the plan made for the true object."""
    params = with_changes(changes)
    recs = evaluate(POLICIES, range(1, 7), seed=0, env_kwargs={"params": params})
    y = metrics.yardsticks(recs)
    out = {"entries": metrics.paper_agreement(recs)[0],
           "kinds": {k: v[0] for k, v in y.kinds.items()}, "s2": y.s2[0],
           "dy_offset_cm": y.dy_offset_cm, "claims": metrics.hard_claims_hold(recs),
           "claims_ideal": False, "success": None, "noise_held": None, "true_plan": None}
    if out["claims"]:
        ideal = evaluate(POLICIES, range(1, 7), seed=0,
                         env_kwargs={"params": params, "detection": "ideal"})
        out["claims_ideal"] = metrics.hard_claims_hold(ideal)
    if out["claims"] and out["claims_ideal"]:
        env = make_env("random", params=params)
        policy = make_policy("petri-net", env)
        out["success"] = float(np.mean([bool(run_episode(env, policy, seed=s)[0]["is_success"])
                                        for s in range(objects)]))
        env.close()
        out["noise_held"] = sum(metrics.hard_claims_hold(evaluate(
            POLICIES, range(1, 7), seed=s, env_kwargs={"params": params, "sensor_noise": True}))
            for s in range(noise_seeds))
        if true_plan:
            out["true_plan"] = true_plan_success(params, true_plan)
    return out


def true_plan_success(params, n: int) -> float:
    """The Petri net's success on the ceiling's objects (BENCH_SEED..) with w_r made for each
    true object (baselines/ceiling.py's privileged run)."""
    return float(np.mean(true_plan_wins(range(BENCH_SEED, BENCH_SEED + n), params=params)))


def score(f: dict, noise_seeds: int) -> float:
    k = f["kinds"]
    s = (f["entries"] + 0.5 * (sum(min(k[n], t) for n, t in TARGETS.items()) + 2 * f["s2"])
         - 5.0 * max(0.0, abs(f["dy_offset_cm"]) - 0.2))
    if f["success"] is None:
        return s - 200.0
    return (s + 100.0 * f["success"] + 10.0 * f["noise_held"] / max(noise_seeds, 1)
            + 50.0 * (f.get("true_plan") or 0.0))


def _study(storage: str, st: Structure, seed: int):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        study_name=st.name,
        storage=JournalStorage(JournalFileBackend(storage)), direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=40), load_if_exists=True)


def _worker(args, seed: int, n: int) -> None:
    st = structure_of(args)

    def objective(trial):
        values = {name: trial.suggest_float(name, lo, hi, log=log)
                  for name, _, lo, hi, _, log in st.space}
        f = figures(changes_of(values, st), args.objects, args.noise_seeds,
                    args.true_plan_objects)
        for k, v in f.items():
            trial.set_user_attr(k, v)
        return score(f, args.noise_seeds)

    _study(args.storage, st, seed).optimize(objective, n_trials=n)


def row(label, values: dict, f: dict, noise_seeds: int, st: Structure) -> str:
    k = f["kinds"]
    success = "-" if f["success"] is None else f"{f['success']:.3f}"
    noise = "-" if f["noise_held"] is None else f"{f['noise_held']}/{noise_seeds}"
    return (f"| {label} | {f['entries']} | {k['phases']} | {k['Q_e']} | {k['n_uV']} | "
            f"{k['n_uP']} | {k['dy']} | {f['dy_offset_cm']:+.2f} | {f['s2']} | "
            f"{'yes' if f['claims'] and f['claims_ideal'] else 'no'} | {noise} | {success} | "
            + f"{'-' if f.get('true_plan') is None else format(f['true_plan'], '.3f')} | "
            + " | ".join(f"{values[s[0]]:.3g}" for s in st.space) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sample-time", type=float, default=0.1, help="t_a, s (default 0.1)")
    ap.add_argument("--trials", type=int, default=1500, help="in all, over the workers")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--objects", type=int, default=200,
                    help="random objects for the Petri net's success in each trial")
    ap.add_argument("--noise-seeds", type=int, default=6,
                    help="sensor-noise seeds on which each trial's hard claims are counted")
    ap.add_argument("--pwm", action="store_true",
                    help="search the valves' shortest pulse too (ControllerParams."
                         "valve_min_duty, 0..1; 1 is the on/off valves)")
    ap.add_argument("--min-duty", type=float,
                    help="every trial with the valves' shortest pulse fixed at this fraction "
                         "of the sample (ControllerParams.valve_min_duty, 0..1)")
    ap.add_argument("--hold", default="v5",
                    help="what each joint of a touching finger holds (PlanParams.hold): v5 "
                         "(torque,posture; the default), torque (every joint, the paper's), or "
                         "a comma-separated list of torque/posture per joint position")
    ap.add_argument("--free-motion", action="store_true",
                    help="search the position loop of a finger without detected contact on its "
                         "own (ControllerParams.free_angle_tolerance, free_flow_gain)")
    ap.add_argument("--around", type=float, default=0.0,
                    help="search SPACE only within this fraction around v6's values (0..0.9; "
                         "0, the default: SPACE's whole ranges)")
    ap.add_argument("--true-plan-objects", type=int, default=0,
                    help="objects with the plan made for the true object in each trial's score")
    ap.add_argument("--storage", default="runs/fit/yardsticks.log")
    ap.add_argument("--out", help="folder of the results (default: a new temporary one; "
                                  "benchmarks/fit holds the committed ones)")
    args = ap.parse_args()
    for name, lo, hi in (("sample_time", 0.01, 0.2), ("trials", 0, 100000), ("workers", 1, 64),
                         ("objects", 1, 100000), ("noise_seeds", 0, 100),
                         ("true_plan_objects", 0, 100000)):
        v = getattr(args, name)
        if not lo <= v <= hi:
            sys.exit(f"error: --{name.replace('_', '-')} must be in {lo}..{hi}, got {v}")
    if not 0.0 <= args.around <= 0.9:
        sys.exit(f"error: --around must be in 0..0.9, got {args.around}")
    if args.min_duty is not None and not (0.0 <= args.min_duty <= 1.0 and not args.pwm):
        sys.exit(f"error: --min-duty must be in 0..1 and not given with --pwm, got "
                 f"{args.min_duty}")
    if args.hold != "v5":
        try:
            with_changes(changes_of(v5_values(structure_of(args)), structure_of(args)))
        except ValueError as e:
            sys.exit(f"error: --hold: {e}")
    args.out = out_or_temporary(args.out, "fit_yardsticks")

    Path(args.storage).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    st = structure_of(args)
    study = _study(args.storage, st, 0)
    if not study.trials:  # v5 and v6 themselves first (their values lie inside SPACE's ranges;
        # v6's inside the narrowed ones of --around, v5's not always)
        if not st.around:
            study.enqueue_trial(v5_values(st))
        study.enqueue_trial(v6_values(st))
    try:
        run_remaining(study, args.trials, args.workers, _worker, lambda i, n: (args, i, n))
    except RuntimeError as e:  # a dead worker: one line, the journal kept
        sys.exit(f"error: {e}")
    report(_study(args.storage, st, 0), args,
           time.perf_counter() - t0)


def report(study, args, wall: float) -> None:
    import optuna

    st = structure_of(args)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    graspers = [t for t in done if t.user_attrs["success"] is not None]
    by_success = sorted((t for t in graspers if t.user_attrs["entries"] >= 60),
                        key=lambda t: -t.user_attrs["success"])[:5]
    by_entries = sorted((t for t in graspers if t.user_attrs["success"] >= 0.9),
                        key=lambda t: -t.value)[:5]
    v5 = figures(changes_of(v5_values(st), st), args.objects, args.noise_seeds,
                 args.true_plan_objects)
    ta_ms = f"{args.sample_time * 1e3:g}"
    cmd = "python scripts/fit_yardsticks.py " + " ".join(sys.argv[1:])
    rows = {"success, of those with >= 60 entries": by_success,
            "entries, of those with success >= 0.90": by_entries}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = st.name
    (out / f"{stem}.json").write_text(json.dumps(
        {"command": cmd.strip(), "wall_s": wall, "trials": len(done),
         "keep_claims": len(graspers), "sample_time": args.sample_time,
         "objects": args.objects, "noise_seeds": args.noise_seeds,
         "v5": {"params": v5_values(st), **v5},
         "best": {k: [{"trial": t.number, "params": t.params, **t.user_attrs} for t in v]
                  for k, v in rows.items()}}, indent=2) + "\n")
    head = ("| trial | entries | phases | Q_e | n_uV | n_uP | dy | dy offset cm | S2 | claims | "
            "claims under noise | success | true-plan success | "
            + " | ".join(s[0] for s in st.space) + " |")
    lines = [f"Command: `{cmd.strip()}` ({wall:.0f} s this call; {len(done)} trials in the "
             f"journal, {len(graspers)} keep every hard claim noise-free and with ideal "
             "detection)", "",
             f"FluidGrip-v5's structure at t_a = {args.sample_time:g} s (RK4 step kept; "
             + ("the valves' shortest pulse searched" if args.pwm else
                "on/off valves" if args.min_duty is None else
                f"the valves pulse width modulated, shortest pulse {args.min_duty:g} of a "
                "sample") + ("" if args.hold == "v5" else f", plan.hold {args.hold}") + "), the "
             f"Petri net's success on random objects 0-{args.objects - 1}, the noise seeds 0-"
             f"{args.noise_seeds - 1} with every hard claim; per kind, the entries "
             "within tolerance (of 10, 12, 12, 12, 10; S2 of 6). The issue's targets: n_uV >= 10, "
             "n_uP >= 10, dy >= 7 with the offset within 0.2 cm, S2 6, Q_e 12, entries >= 60, "
             "success >= 0.90.", ""]
    for title, ts in rows.items():
        lines += [f"Best by {title}:", "", head, "|---" * (13 + len(st.space)) + "|",
                  row(f"v5 at {ta_ms} ms" + ("" if args.min_duty is None else " with it"),
                      v5_values(st), v5, args.noise_seeds, st)]
        lines += [row(t.number, t.params, t.user_attrs, args.noise_seeds, st)
                  for t in ts]
        lines += [""] if ts else ["", "(none)", ""]
    (out / f"{stem}.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
