"""Fuzz the latest FluidGrip with extreme action patterns on random objects; record what breaks.

    python scripts/fuzz.py --episodes 10000 --workers 2 [--out benchmarks]

Each episode draws an object (half from the full ranges `ObjectParams` accepts, log-uniform in
mass, stiffness and damping; half the scenario "random", plus Table II now and then), an action
pattern
(uniform random, bang-bang per joint, constant +-1, alternation every step, the plan with random
spikes) and options (sensor noise, detection delay, detector model error), all from one seed per
episode. After every step it measures `fluidgrip_env.diagnostics.measure`; results go to
fuzz.json and fuzz.md in --out, with the command.
"""

from __future__ import annotations

import argparse
import sys
import time
from multiprocessing import get_context

import numpy as np

from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
from fluidgrip_env.versions import LATEST

PATTERNS = ("uniform", "bang_bang", "constant", "alternate", "plan_spikes")
MAXIMA = ("p_max", "penetration_rel", "fluid_error", "angle_max", "omega_max", "object_speed")


def actions(pattern, rng, env, k_max):
    from fluidgrip_env.diagnostics import action_pattern

    n = env.action_space.shape[0]
    if pattern != "plan_spikes":
        return action_pattern(pattern, rng, n, k_max)
    plan = env.unwrapped.plan
    base = np.array([env.unwrapped.reference_to_action(plan.phi[k], plan.torque[k])
                     for k in range(k_max)], dtype=float)
    spikes = rng.random(base.shape) < 0.1
    return np.where(spikes, rng.choice([-1.0, 1.0], base.shape), base)


def log_uniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def accepted_object(rng):
    """An object anywhere in the ranges ObjectParams accepts; three in four within the fingers'
    reach (|x| <= 6 cm, 0 <= y <= 12 cm), where contact happens."""
    from fluidgrip_env.params import ObjectParams

    if rng.random() < 0.75:
        pos = (rng.uniform(-0.06, 0.06), rng.uniform(0.0, 0.12))
    else:
        pos = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
    mu_s = float(rng.uniform(0.0, 2.0))
    return ObjectParams(radius=float(rng.uniform(1e-3, 0.1)), position=tuple(map(float, pos)),
                        mass=log_uniform(rng, 1e-3, 10.0), stiffness=log_uniform(rng, 10.0, 1e5),
                        damping=0.0 if rng.random() < 0.1 else log_uniform(rng, 1e-3, 50.0),
                        static_friction=mu_s, kinetic_friction=float(rng.uniform(0.0, mu_s)))


def episode(seed: int) -> dict:
    import gymnasium as gym

    import fluidgrip_env
    from fluidgrip_env.diagnostics import measure
    from fluidgrip_env.envs.fluidgrip import ObjectOverlapError

    rng = np.random.default_rng(seed)
    u = rng.random()
    scenario = (accepted_object(rng) if u < 0.5 else "random" if u < 0.9
                else int(rng.integers(1, 7)))
    kwargs = {"scenario": scenario, "sensor_noise": bool(rng.random() < 0.3),
              "detection_delay": int(rng.integers(0, 3)),
              "detector_model_error": float(rng.uniform(-0.2, 0.2))}
    try:
        env = gym.make(fluidgrip_env.LATEST, **kwargs)
    except ObjectOverlapError:
        # a finger touches the object at rest: no episode (the env refuses it by design)
        return {"seed": seed, "overlap": True}
    if not isinstance(scenario, (int, str)):
        kwargs["scenario"] = {k: getattr(scenario, k) for k in ("radius", "position", "mass",
                                                                "stiffness", "damping",
                                                                "static_friction",
                                                                "kinetic_friction")}
    env.reset(seed=seed)
    pattern = PATTERNS[int(rng.integers(len(PATTERNS)))]
    acts = actions(pattern, rng, env, env.unwrapped.k_max).astype(np.float32)
    worst = {"p_max": -1e300, "p_min": 1e300, "penetration_rel": 0.0, "fluid_error": 0.0,
             "angle_min": 1e300, "angle_max": -1e300, "omega_max": 0.0, "object_speed": 0.0}
    bad = []
    steps = 0
    for a in acts:
        obs, r, term, trunc, info = env.step(a)
        steps += 1
        m = measure(env)
        if not (m["finite"] and np.isfinite(r) and np.all(np.isfinite(obs))):
            bad.append("non-finite")
        if m["obs_clipped"] or not env.observation_space.contains(obs):
            bad.append("observation outside its space")
        for key in MAXIMA:
            worst[key] = max(worst[key], m[key])
        for key in ("p_min", "angle_min"):
            worst[key] = min(worst[key], m[key])
        if term:
            bad.append(info.get("failure", "terminated"))
            break
    return {"seed": seed, "overlap": False, "pattern": pattern, "kwargs": kwargs,
            "steps": steps, "findings": sorted(set(bad)), **worst}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args(argv)
    args.out = out_or_temporary(args.out, "fuzz")
    seeds = range(args.seed, args.seed + args.episodes)
    t0 = time.perf_counter()
    with get_context("spawn").Pool(args.workers) as pool:
        results = list(pool.imap_unordered(episode, seeds, chunksize=20))
    wall = time.perf_counter() - t0
    overlap = sum(r["overlap"] for r in results)
    results = [r for r in results if not r["overlap"]]
    findings = [r for r in results if r["findings"]]
    summary = {
        "command": "python scripts/fuzz.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "env_id": LATEST, "episodes": len(results), "refused_overlap": overlap,
        "steps": int(sum(r["steps"] for r in results)),
        "wall_s": wall, "episodes_with_findings": len(findings),
        "findings": {f: sum(f in r["findings"] for r in findings)
                     for f in sorted({f for r in findings for f in r["findings"]})},
        "examples": findings[:10],
        "worst": {k: (max if k in MAXIMA else min)(r[k] for r in results)
                  for k in (*MAXIMA, "p_min", "angle_min")},
        "by_pattern": {p: sum(r["pattern"] == p for r in results) for p in PATTERNS},
    }
    w = summary["worst"]
    lines = [f"Command: `{summary['command'].strip()}`", "",
             f"{summary['episodes']} episodes ({overlap} more objects refused: a finger "
             f"touches them at rest), {summary['steps']} steps in {wall:.0f} s; "
             f"episodes with findings: {summary['episodes_with_findings']}", "",
             *[f"- {n} x {text}" for text, n in summary["findings"].items()], "",
             "| bound | worst seen |", "|---|---|",
             f"| chamber pressure max | {w['p_max'] / 1e5:.2f} bar |",
             f"| chamber pressure min | {w['p_min'] / 1e5:.2f} bar |",
             f"| penetration / object radius | {w['penetration_rel']:.3f} |",
             f"| fluid balance error | {w['fluid_error']:.2e} m^3 |",
             f"| joint angle range | {np.degrees(w['angle_min']):.1f} .. "
             f"{np.degrees(w['angle_max']):.1f} deg |",
             f"| joint speed max | {w['omega_max']:.1f} rad/s |",
             f"| object speed max | {w['object_speed']:.3f} m/s |", "",
             "Patterns: " + ", ".join(f"{k} {v}" for k, v in summary["by_pattern"].items())]
    write_report(args.out, "fuzz", summary, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
