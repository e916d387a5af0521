"""How far do the controller's global gains (and the pad friction) go towards Tables III/IV and
towards claims that survive sensor noise? A two-objective optuna search (issue 18).

    python scripts/fit_controller.py [--objective pareto|entries] [--trials 3000] \
        [--workers 2] [--seeds 10] [--sample-time 0.05] [--success-objects 0] \
        [--storage runs/fit/journal.log] [--out benchmarks/fit]

Each trial sets the parameters of SPACE (global: the same for every scenario and policy) and runs
both baselines on the six Table II scenarios: noise-free at seed 0, and with the default sensor
noise at reset seeds 0..S-1. Maximised, both:
1. agreement: the Table III/IV entries within tolerance (metrics.paper_agreement) of the
   noise-free runs plus their mean over the noisy runs, so a configuration cannot buy claim
   margins by making one policy worse under noise (0-144);
2. robustness: the noise seeds on which every hard claim of `metrics.claims` holds (0-S).
Constraints: every hard claim holds on the noise-free runs, and with ideal detection; with
`--success-objects N`, also the Petri net's success on N random objects >= `--success-min`
(the issue's 0.85), so that a fit to six scenarios must still grasp objects beyond them.
`--sample-time` runs every trial at another t_a (an assumed parameter, docs/calibration.md,
appendix §3), with the RK4 step kept (the substeps scale with t_a).
`--objective entries` asks only how many entries any configuration reaches: it maximises the
noise-free entries under the noise-free claims (no noisy runs), and reports
the best trials with their figures under noise.
K_R (the weighting of Q_e's torque term) is a reading of the paper, not a gain: not searched.

The search resumes from --storage (optuna's journal file, shared by the workers); the study's
name holds the objective, t_a and the success constraint, so that trials made under other
settings never mix. The Pareto front (or the best trials), with the defaults' figures for
reference, goes to <out>/<study name>.json and .md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from pathlib import Path

from fluidgrip_env import metrics
from fluidgrip_env.baselines.evaluate import evaluate, make_env, make_policy, run_episode
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.baselines.trials import run_remaining
from fluidgrip_env.params import DEG, GripperParams

POLICIES = (metrics.LC, metrics.NC)  # the paper's runs with and without coordination
# (trial name, params group, field, low, high, scale to SI); joint pairs scale their default
SPACE = (
    ("angle_tolerance_deg", "controller", "angle_tolerance", 0.5, 4.0, DEG),
    ("position_flow_gain", "controller", "position_flow_gain", 0.3, 2.0, 1.0),
    ("position_keep_open", "controller", "position_keep_open", 0.3, 1.5, 1.0),
    ("flow_gain", "controller", "flow_gain", 0.3, 1.2, 1.0),
    ("keep_open", "controller", "keep_open", 0.3, 1.2, 1.0),
    ("reverse_ratio", "controller", "reverse_ratio", 1.0, 3.0, 1.0),
    ("torque_tolerance_rel", "controller", "torque_tolerance_rel", 0.05, 0.35, 1.0),
    ("torque_overshoot_deg", "controller", "torque_overshoot", 8.0, 40.0, DEG),
    ("torque_deadband_deg", "controller", "torque_deadband", 0.0, 5.0, DEG),
    ("compliance_raise", "controller", "compliance_raise", 0.0, 2.0, 1.0),
    ("integral_gain", "controller", "integral_gain", 0.0, 1.0, 1.0),
    ("torque_weight", "controller", "torque_weight", 1.0, 3.0, 1.0),
    ("position_torque_limit", "controller", "position_torque_limit", 0.5, 2.0, 1.0),
    ("pad_friction", "contact", "pad_friction", 0.3, 1.0, 1.0),
    # M_on and M_off together, as multiples of their defaults (M_off / M_on stays 1/2)
    ("detection_scale", "detection", ("on_torque", "off_torque"), 0.8, 2.0, None),
)


def defaults() -> dict:
    """The trial values of the default parameters."""
    p = GripperParams()
    out = {}
    for name, group, fld, _, _, scale in SPACE:
        out[name] = 1.0 if scale is None else getattr(getattr(p, group), fld) / scale
    return out


def pulsed() -> dict:
    """0.9.0's pulsed position loop (docs/calibration.md, appendix §2: tried, not adopted)."""
    return {**defaults(), "angle_tolerance_deg": 3.5, "position_flow_gain": 1.6,
            "position_keep_open": 0.5, "flow_gain": 0.8, "keep_open": 1.0, "reverse_ratio": 1.5,
            "torque_tolerance_rel": 0.25}


def params_of(values: dict, sample_time: float | None = None) -> GripperParams:
    """GripperParams with the trial values of SPACE, at `sample_time` (s) if given: the substeps
    scale with it (round(t_a / h)), so that the RK4 step stays the default's h."""
    base = GripperParams()
    if sample_time is not None:
        step = base.sim.step
        base = dataclasses.replace(base, sim=dataclasses.replace(
            base.sim, sample_time=sample_time, substeps=max(1, round(sample_time / step))))
    changes: dict[str, dict] = {}
    for name, group, fld, _, _, scale in SPACE:
        g = changes.setdefault(group, {})
        if scale is None:
            for f in fld:
                g[f] = tuple(values[name] * v for v in getattr(getattr(base, group), f))
        else:
            g[fld] = values[name] * scale
    return dataclasses.replace(base, **{g: dataclasses.replace(getattr(base, g), **kv)
                                        for g, kv in changes.items()})


def figures(params: GripperParams, seeds: int) -> dict:
    """Agreement and claims of one configuration (the trial's objectives and constraints)."""
    clean = evaluate(POLICIES, range(1, 7), seed=0, env_kwargs={"params": params})
    out = {"within": metrics.paper_agreement(clean)[0], "claims": metrics.hard_claims_hold(clean),
           "claims_ideal": False, "held": 0, "within_noise_mean": 0.0}
    if not out["claims"] or seeds == 0:
        return out  # infeasible (the noisy runs would not change that), or not asked
    ideal = evaluate(POLICIES, range(1, 7), seed=0,
                     env_kwargs={"params": params, "detection": "ideal"})
    out["claims_ideal"] = metrics.hard_claims_hold(ideal)
    held, within = 0, 0
    for s in range(seeds):
        recs = evaluate(POLICIES, range(1, 7), seed=s,
                        env_kwargs={"params": params, "sensor_noise": True})
        held += metrics.hard_claims_hold(recs)
        within += metrics.paper_agreement(recs)[0]
    out["held"], out["within_noise_mean"] = held, within / seeds
    return out


def random_success(params: GripperParams, objects: int) -> float:
    """The Petri net's success on random objects (reset seeds 0..objects-1): does a
    configuration fitted on six scenarios generalise? The issue asks >= 0.85."""
    env = make_env("random", params=params)
    policy = make_policy("petri-net", env)
    ok = sum(bool(run_episode(env, policy, seed=s)[0]["is_success"]) for s in range(objects))
    env.close()
    return ok / objects


def _objective(trial, cfg: Search):
    values = {name: trial.suggest_float(name, lo, hi) for name, _, _, lo, hi, _ in SPACE}
    params = params_of(values, cfg.sample_time)
    objective = cfg.objective
    f = figures(params, cfg.seeds if objective == "pareto" else 0)
    for k in ("within", "claims", "claims_ideal", "held", "within_noise_mean"):
        trial.set_user_attr(k, f[k])
    # optuna's constraints: <= 0 is feasible
    constraint = {"claims": 0.0 if f["claims"] else 1.0}
    if objective == "pareto":
        constraint["claims_ideal"] = 0.0 if f["claims_ideal"] else 1.0
    if cfg.success_objects:
        # only where the claims hold: the others are infeasible whatever their success
        ok = max(constraint.values()) <= 0.0
        success = random_success(params, cfg.success_objects) if ok else -1.0
        trial.set_user_attr("success_random", success)
        constraint["success"] = 0.0 if success >= cfg.success_min else 1.0
    trial.set_user_attr("constraint", list(constraint.values()))
    for key, value in constraint.items():
        trial.set_constraint(key, value)
    if objective == "entries":
        return float(f["within"])
    return float(f["within"] + f["within_noise_mean"]), float(f["held"])


@dataclasses.dataclass(frozen=True)
class Search:
    """What a search asks: its objective, noise seeds, sample time and success constraint."""

    objective: str = "pareto"
    seeds: int = 10
    sample_time: float | None = None    # s; None: the params' default
    success_objects: int = 0            # 0: no constraint on random objects
    success_min: float = 0.85

    def study_name(self) -> str:
        """fit_controller_<objective>[_ta<ms>ms][_success<N>x<min>]; plain for the defaults."""
        name = f"fit_controller_{self.objective}"
        if self.sample_time is not None:
            name += f"_ta{self.sample_time * 1e3:g}ms"
        if self.success_objects:
            name += f"_success{self.success_objects}x{self.success_min:g}"
        return name


def _study(storage: str, cfg: Search, sampler_seed: int):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=50)
    return optuna.create_study(study_name=cfg.study_name(),
                               storage=JournalStorage(JournalFileBackend(storage)),
                               directions=["maximize"] * (2 if cfg.objective == "pareto"
                                                          else 1),
                               sampler=sampler, load_if_exists=True)


def _worker(storage: str, cfg: Search, worker: int, n_trials: int) -> None:
    study = _study(storage, cfg, worker)
    study.optimize(lambda t: _objective(t, cfg), n_trials=n_trials)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objective", choices=("pareto", "entries"), default="pareto")
    ap.add_argument("--trials", type=int, default=3000, help="in all, over the workers")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=10, help="sensor-noise reset seeds")
    ap.add_argument("--objects", type=int, default=200,
                    help="random objects for the Petri net's success of the reported trials")
    ap.add_argument("--sample-time", type=float, default=None,
                    help="t_a of every trial, s (default: the params' 0.05)")
    ap.add_argument("--success-objects", type=int, default=0,
                    help="constrain the Petri net's success on this many random objects (0: off)")
    ap.add_argument("--success-min", type=float, default=0.85,
                    help="the success that constraint asks for")
    ap.add_argument("--storage", default="runs/fit/journal.log")
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks/fit holds the committed ones)")
    args = ap.parse_args()
    args.out = out_or_temporary(args.out, "fit_controller")
    for name, lo, hi in (("trials", 0, 100000), ("workers", 1, 64), ("seeds", 1, 100),
                         ("objects", 1, 100000), ("success_objects", 0, 100000),
                         ("success_min", 0.0, 1.0), ("sample_time", 0.01, 0.2)):
        v = getattr(args, name)
        if v is not None and not lo <= v <= hi:
            sys.exit(f"error: --{name.replace('_', '-')} must be in {lo}..{hi}, got {v}")
    # the default t_a given explicitly is the default search, not one of its own
    ta = None if args.sample_time == GripperParams().sim.sample_time else args.sample_time
    cfg = Search(args.objective, args.seeds, ta, args.success_objects, args.success_min)
    try:
        import optuna  # noqa: F401  (the rl extra brings it)
        optuna.trial.Trial.set_constraint  # noqa: B018  (optuna >= 5)
    except (ImportError, AttributeError):
        sys.exit("error: the search needs optuna >= 5: pip install -e '.[rl]'")
    Path(args.storage).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    study = _study(args.storage, cfg, 0)
    if not study.trials:  # the search starts from the defaults and 0.9.0's pulsed loop
        study.enqueue_trial(defaults())
        study.enqueue_trial(pulsed())
    try:
        run_remaining(study, args.trials, args.workers, _worker,
                      lambda i, n: (args.storage, cfg, i, n))
    except RuntimeError as e:  # a dead worker: one line, the journal kept
        sys.exit(f"error: {e}")
    report(_study(args.storage, cfg, 0), args, cfg, time.perf_counter() - t0)


def report(study, args, cfg: Search, wall: float) -> None:
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    feasible = [t for t in done if max(t.user_attrs["constraint"]) <= 0.0]
    refs = {"defaults": defaults(), "0.9.0 pulsed loop": pulsed()}
    ta = cfg.sample_time
    ref_figs = {k: figures(params_of(v, ta), args.seeds) for k, v in refs.items()}
    for k, v in refs.items():
        ref_figs[k]["success_random"] = random_success(params_of(v, ta), args.objects)
    if args.objective == "pareto":
        best = sorted(study.best_trials, key=lambda t: (-t.values[1], -t.values[0]))
        rows = [{"trial": t.number, "params": t.params,
                 **{k: t.user_attrs[k] for k in ("within", "within_noise_mean", "held",
                                                 "claims_ideal")}} for t in best]
        # PED-ANOVA ranks the parameters that reach low target values: maximised, so negated
        targets = {"agreement": lambda t: -t.values[0],
                   "claims under noise": lambda t: -t.values[1]}
        title = (f"Pareto front: Table III/IV entries within tolerance (of 72) noise-free plus "
                 f"their mean over the noise seeds 0-{args.seeds - 1}, against the seeds on "
                 "which every hard claim holds; feasible: every hard claim holds noise-free and "
                 "with ideal detection. First rows: the defaults and 0.9.0's pulsed loop.")
    else:
        best = sorted(feasible, key=lambda t: -t.values[0])[:10]
        # the best trials' figures under noise and with ideal detection, run now
        rows = [{"trial": t.number, "params": t.params,
                 **{k: v for k, v in figures(params_of(t.params, ta), args.seeds).items()
                    if k != "claims"}} for t in best]
        targets = {"entries": lambda t: -t.values[0]}
        title = ("The ten trials with the most Table III/IV entries within tolerance (of 72), "
                 "noise-free, among those keeping every hard claim noise-free; their figures "
                 f"under noise (seeds 0-{args.seeds - 1}) and with ideal detection run after "
                 "the search. First rows: the defaults and 0.9.0's pulsed loop.")
    rows = [r for r in rows if r["params"] not in refs.values()]  # they are the first rows
    for r in rows:
        r["success_random"] = random_success(params_of(r["params"], ta), args.objects)
    importance = {}
    # over the feasible trials only (the others' values mean little), and not over a handful
    if len(feasible) >= 10:
        ranked = optuna.create_study(directions=study.directions)
        ranked.add_trials(feasible)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="PedAnovaImportanceEvaluator")
            importance = {name: optuna.importance.get_param_importances(ranked, target=target)
                          for name, target in targets.items()}
    cmd = "python scripts/fit_controller.py " + " ".join(sys.argv[1:])
    setting = (f"Sample time {GripperParams().sim.sample_time if ta is None else ta:g} s. "
               + (f"Also feasible only with the Petri net's success on {cfg.success_objects} "
                  f"random objects (reset seeds 0-{cfg.success_objects - 1}) at least "
                  f"{cfg.success_min:g}." if cfg.success_objects else
                  "No constraint on random objects."))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the default Pareto study writes fit_controller.md/.json
    stem = cfg.study_name().replace("fit_controller_pareto", "fit_controller")
    (out / f"{stem}.json").write_text(json.dumps(
        {"command": cmd.strip(), "wall_s": wall, "trials": len(done), "feasible": len(feasible),
         "seeds": args.seeds, "config": dataclasses.asdict(cfg),
         "references": {k: {"params": refs[k], **f} for k, f in ref_figs.items()}, "rows": rows,
         "importance": importance}, indent=2) + "\n")
    names = [s[0] for s in SPACE]
    lines = [f"Command: `{cmd.strip()}` ({wall:.0f} s this call; {len(done)} trials in the "
             f"journal, {len(feasible)} feasible)", "", title, "", setting, "",
             f"Petri net success: on {args.objects} random objects (reset seeds 0-"
             f"{args.objects - 1}).", "",
             "| trial | within | within, noise mean | claims hold under noise | ideal "
             "detection | Petri net success | " + " | ".join(names) + " |",
             "|---" * (6 + len(names)) + "|"]
    for label, r, p in ([(k, ref_figs[k], refs[k]) for k in refs]
                        + [(r["trial"], r, r["params"]) for r in rows]):
        # a configuration that loses a claim noise-free is not run with noise or ideal detection
        ran = r.get("claims", True)
        noisy = (f"{r['within_noise_mean']:.1f} | {r['held']}/{args.seeds} | "
                 f"{'yes' if r['claims_ideal'] else 'no'}") if ran else "- | - | -"
        lines.append(f"| {label} | {r['within']} | {noisy} | {r['success_random']:.3f} | "
                     + " | ".join(f"{p[n]:.3g}" for n in names) + " |")
    if cfg.success_objects:
        # how near the search came: the trials that failed on random objects only
        near = [t for t in done if t.user_attrs.get("success_random", -1.0) >= 0.0]
        top = max(near, key=lambda t: t.user_attrs["success_random"], default=None)
        lines += ["", f"{len(near)} trials keep every hard claim noise-free"
                  + (" and with ideal detection" if args.objective == "pareto" else "")
                  + (f"; the best success on the random objects among them: "
                     f"{top.user_attrs['success_random']:.3f} (trial {top.number}: "
                     f"{top.user_attrs['within']} entries"
                     + (f", claims on {top.user_attrs['held']}/{args.seeds} noise seeds"
                        if args.objective == "pareto" else "") + ")" if top else "") + "."]
    for name, imp in importance.items():
        top = ", ".join(f"{k} {v:.2f}" for k, v in list(imp.items())[:5])
        lines += ["", f"Parameter importance for {name} (optuna's PED-ANOVA over the feasible "
                  f"trials): {top}"]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
