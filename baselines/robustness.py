"""The controller's robustness yardsticks: does better information never grasp less, do
references perturbed as a residual policy perturbs them still grasp, and do the paper's claims
hold in a region of the gains rather than at a point?

`measure(params, sets)` runs all of them for one set of parameters and returns a JSON-able dict
with the figures and the yardsticks missed; `scripts/bench_robustness.py` writes it to
benchmarks/robustness.{json,md}, and the calibration (`scripts/fit_robustness.py`) scores the
worst case over the stencil of the gains with the same functions.

- information: the Petri net on random objects with the plan made for the planned object and
  with the plan made for the true one (paired by object, exact McNemar), and the plan alone both
  ways;
- perturbed references: a = a_PN + 0.25 r, clipped, on the angle half or the torque half of the
  action, with r a bias of +-0.05 per entry and episode, or drawn from N(0, 0.1) every sample;
  r is drawn from a generator of the experiment's own, seeded per object (it perturbs the
  policy, not the env);
- the region: every positive controller gain x0.9 and x1.1 one at a time, and random
  combinations within +-10 %: the hard claims with the model's and with ideal detection, the
  entries within tolerance, and the true plan against the planned one;
- the paper: Tables III/IV per kind, and under the documented sensor noise the phase claims per
  seed, the paired 95 % CI of LC's Q_e minus no-LC's, and the mean difference of n_uV.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
from typing import NamedTuple

import numpy as np
from scipy.stats import binomtest
from scipy.stats import t as student_t

from fluidgrip_env import metrics
from fluidgrip_env.baselines.ceiling import random_objects
from fluidgrip_env.baselines.evaluate import evaluate, make_env, make_policy, run_episode
from fluidgrip_env.baselines.specs import SCRIPTED
from fluidgrip_env.baselines.trivial import TRIVIAL
from fluidgrip_env.params import GripperParams

POLICIES = SCRIPTED
STEP = 0.25          # a = a_PN + STEP r
BIAS = 0.05          # r's bias per episode
SIGMA = 0.1          # r's standard deviation per sample
CHANNELS = tuple((half, kind) for half in ("phi", "m") for kind in ("bias", "noise"))
SPREAD = 0.1         # the stencil: each gain x (1 -+ SPREAD)
# the thresholds
PN_MIN, TRUE_MIN, NC_TRUE_MIN, PERTURB_MIN = 0.92, 0.97, 0.95, 0.85
REGION_SHARE, RANDOM_HELD, ENTRIES_MIN, ENTRIES_REGION_MIN = 0.9, 0.8, 60, 55
NOISE_PHASES_SHARE = 0.95  # 19 of 20 seeds
LOWER_P = 0.05       # "significantly below": exact McNemar, one-sided direction, p < 0.05


class Sets(NamedTuple):
    """Which objects (reset seeds of the random objects) and noise seeds each yardstick uses:
    none of them is one the calibration scores on, unless the caller says so."""

    info: range = range(3000, 3400)       # information: 400 objects
    perturb: range = range(3400, 3600)    # perturbed references: 200 objects per channel
    region: range = range(3600, 3700)     # each perturbation of the gains: 100 objects
    noise: range = range(100, 120)        # sensor-noise seeds of the paper's scenarios
    combinations: int = 20                # random +-10 % combinations of every gain
    combination_seed: int = 7


FULL = Sets()
QUICK = Sets(range(3000, 3100), range(3400, 3500), range(3600, 3650), range(100, 105), 0)


def gains(params: GripperParams) -> list[str]:
    """The controller's positive gains: every field of ControllerParams that is a positive
    float or a tuple of them and accepts x(1 -+ SPREAD) (a fraction at its bound does not)."""
    c = params.controller
    names = []
    for f in dataclasses.fields(c):
        v = getattr(c, f.name)
        positive = (isinstance(v, float) and v > 0.0) or (
            isinstance(v, tuple) and v and all(isinstance(x, float) and x > 0.0 for x in v))
        if not positive:
            continue
        try:
            scaled(params, {f.name: 1.0 - SPREAD})
            scaled(params, {f.name: 1.0 + SPREAD})
        except ValueError:
            continue
        names.append(f.name)
    return names


def scaled(params: GripperParams, factors: dict) -> GripperParams:
    """`params` with each named controller gain times its factor."""
    c = params.controller
    new = {k: (tuple(v * f for v in getattr(c, k)) if isinstance(getattr(c, k), tuple)
               else getattr(c, k) * f) for k, f in factors.items()}
    return dataclasses.replace(params, controller=dataclasses.replace(c, **new))


def stencil(params: GripperParams, sets: Sets = FULL) -> list[tuple[str, dict]]:
    """The perturbations of the region: each gain x0.9 and x1.1 alone, then `sets.combinations`
    random combinations of every gain within +-SPREAD."""
    names = gains(params)
    jobs = [(f"{g} x{f:g}", {g: f}) for g in names for f in (1.0 - SPREAD, 1.0 + SPREAD)]
    rng = np.random.default_rng(sets.combination_seed)
    jobs += [(f"random {i}", {g: float(rng.uniform(1.0 - SPREAD, 1.0 + SPREAD)) for g in names})
             for i in range(sets.combinations)]
    return jobs


def success(params: GripperParams, seeds, policy: str = "petri-net", true_plan: bool = False,
            perturb: tuple[str, str] | None = None, **env_kwargs) -> np.ndarray:
    """Per reset seed, whether `policy` grasps that seed's random object: with the plan made for
    the planned object, or (`true_plan`) for the true one; `perturb` = (half, kind) of CHANNELS
    adds STEP r to that half of each action."""
    seeds = [int(s) for s in seeds]
    out = np.zeros(len(seeds), bool)
    shared = None if true_plan else make_env("random", params=params, **env_kwargs)
    objects = random_objects(seeds, params=params, **env_kwargs) if true_plan else None
    for i, s in enumerate(seeds):
        env = shared or make_env(objects[i], params=params, planned_object=objects[i],
                                 **env_kwargs)
        pol = TRIVIAL[policy](env) if policy in TRIVIAL else make_policy(policy, env)
        env.action_space.seed(s)  # the uniform policy's draws, per object
        if perturb is None:
            out[i] = bool(run_episode(env, pol, seed=s)[0]["is_success"])
        else:
            out[i] = _perturbed_episode(env, pol, s, perturb)
        if shared is None:
            env.close()
    if shared is not None:
        shared.close()
    return out


def _perturbed_episode(env, policy, seed: int, perturb: tuple[str, str]) -> bool:
    half, kind = perturb
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset(info)
    n = env.action_space.shape[0] // 2
    part = slice(0, n) if half == "phi" else slice(n, None)
    rng = np.random.default_rng(seed + 17)  # the experiment's own draws, per object
    bias = rng.choice([-BIAS, BIAS], n)
    while True:
        a, _ = policy.predict(obs)
        a = np.array(a, np.float32)
        r = bias if kind == "bias" else rng.normal(0.0, SIGMA, n)
        a[part] = np.clip(a[part] + STEP * r, -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return bool(info["is_success"])


def mcnemar(a: np.ndarray, b: np.ndarray) -> dict:
    """Exact McNemar of paired successes a against b: the discordant counts and the two-sided
    p; `below` where a is significantly below b (p < LOWER_P)."""
    a_only, b_only = int((a & ~b).sum()), int((~a & b).sum())
    p = binomtest(a_only, a_only + b_only).pvalue if a_only + b_only else 1.0
    return {"a_only": a_only, "b_only": b_only, "p": float(p),
            "below": bool(b_only > a_only and p < LOWER_P)}


def broken_claims(records) -> list[str]:
    """The hard claims that do not hold on these records (metrics.claims)."""
    return [c.text for c in metrics.claims(records) if c.hard and not c.holds]


def paper(params: GripperParams, seed: int = 0, **env_kwargs) -> dict:
    """Both baselines on Table II: the entries within tolerance, per kind, the hard claims
    broken."""
    recs = evaluate(POLICIES, range(1, 7), seed=seed, env_kwargs={"params": params,
                                                                  **env_kwargs})
    y = metrics.yardsticks(recs)
    return {"entries": metrics.paper_agreement(recs)[0],
            "kinds": {k: list(v) for k, v in y.kinds.items()}, "s2": list(y.s2),
            "dy_offset_cm": y.dy_offset_cm, "broken": broken_claims(recs), "_records": recs}


def region_point(params: GripperParams, seeds) -> dict:
    """One perturbation of the gains: the entries, the hard claims broken with the model's and
    with ideal detection, and the true plan against the planned one on `seeds`' objects."""
    try:
        nominal = paper(params)
        ideal = paper(params, detection="ideal")
        planned, true = success(params, seeds), success(params, seeds, true_plan=True)
    except ValueError as e:  # a combination outside a parameter's range: nothing to run
        return {"error": str(e)}
    return {"entries": nominal["entries"], "broken": nominal["broken"],
            "broken_ideal": ideal["broken"], "planned": float(planned.mean()),
            "true_plan": float(true.mean()), "true_vs_planned": mcnemar(true, planned)}


def _region_job(job):
    label, params, seeds = job
    return label, region_point(params, seeds)


def noise_statistics(params: GripperParams, seeds) -> dict:
    """Both baselines on Table II under the documented sensor noise, per seed: the seeds on
    which the phase claims hold, and per scenario the paired 95 % CI of LC's Q_e minus no-LC's
    and the mean of LC's n_uV minus no-LC's."""
    held, dq, dv = 0, {s: [] for s in range(1, 7)}, {s: [] for s in range(1, 7)}
    for seed in seeds:
        recs = evaluate(POLICIES, range(1, 7), seed=int(seed),
                        env_kwargs={"params": params, "sensor_noise": True})
        held += metrics.hard_claims_hold(recs, phases_only=True)
        by = {(r["policy"], r["scenario"]): r for r in recs}
        for s in range(1, 7):
            dq[s].append(by[(POLICIES[0], s)]["q_e"] - by[(POLICIES[1], s)]["q_e"])
            dv[s].append(by[(POLICIES[0], s)]["n_uv"] - by[(POLICIES[1], s)]["n_uv"])
    n = len(seeds)

    def ci(d):
        m = float(np.mean(d))
        h = (float(student_t.ppf(0.975, n - 1) * np.std(d, ddof=1) / math.sqrt(n))
             if n > 1 else float("inf"))
        return [m - h, m + h]

    return {"seeds": n, "phase_claims_held": int(held),
            "q_e_ci": {s: ci(dq[s]) for s in range(1, 7)},
            "n_uv_mean_difference": {s: float(np.mean(dv[s])) for s in range(1, 7)}}


def measure(params: GripperParams, sets: Sets = FULL, workers: int = 2) -> dict:
    """Every yardstick for `params` on `sets`; the figures and the list of those missed."""
    nominal = paper(params)
    ideal = paper(params, detection="ideal")
    records = nominal.pop("_records")
    ideal.pop("_records")
    noise = noise_statistics(params, sets.noise)
    pn, pn_true = success(params, sets.info), success(params, sets.info, true_plan=True)
    nc = success(params, sets.info, "no-coordination")
    nc_true = success(params, sets.info, "no-coordination", true_plan=True)
    trivial = {name: float(success(params, sets.perturb, name).mean()) for name in TRIVIAL}
    perturbed = {f"{h} {k}": float(success(params, sets.perturb, perturb=(h, k)).mean())
                 for h, k in CHANNELS}
    jobs = [(label, scaled(params, f), sets.region) for label, f in stencil(params, sets)]
    with mp.get_context("fork").Pool(workers) as pool:
        region = dict(pool.map(_region_job, jobs, chunksize=1))
    out = {
        "paper": {**nominal, "broken_ideal": ideal["broken"]},
        "records": [{k: v for k, v in r.items() if not k.startswith("_")} for r in records],
        "noise": noise,
        "information": {
            "objects": [sets.info.start, sets.info.stop],
            "petri_net": float(pn.mean()), "petri_net_true_plan": float(pn_true.mean()),
            "no_coordination": float(nc.mean()),
            "no_coordination_true_plan": float(nc_true.mean()),
            "true_vs_planned": mcnemar(pn_true, pn),
            "no_coordination_vs_petri_net": mcnemar(nc, pn)},
        "trivial": trivial,
        "perturbed": {"objects": [sets.perturb.start, sets.perturb.stop], **perturbed},
        "region": {"objects": [sets.region.start, sets.region.stop], "gains": gains(params),
                   "points": region},
    }
    out["missed"] = missed(out)
    return out


def region_summary(region: dict) -> dict:
    """Of the region's points: one at a time and random, how many keep every hard claim (with
    the model's detection; with ideal detection too), the least entries, the points where the
    true plan grasps significantly less."""
    pts = region["points"]
    oat = {k: v for k, v in pts.items() if not k.startswith("random")}
    rnd = {k: v for k, v in pts.items() if k.startswith("random")}

    def held(group, ideal=False):
        return sum(1 for v in group.values() if "error" not in v and not v["broken"]
                   and (not ideal or not v["broken_ideal"]))

    return {"one_at_a_time": len(oat), "held": held(oat), "held_ideal": held(oat, True),
            "random": len(rnd), "random_held": held(rnd),
            "entries_min": min((v.get("entries", 0) for v in oat.values()), default=0),
            "true_below": sorted(k for k, v in pts.items()
                                 if "error" in v or v["true_vs_planned"]["below"])}


def missed(out: dict) -> list[str]:
    """The yardsticks that `measure`'s figures miss, one line each."""
    m = []
    p, info, noise = out["paper"], out["information"], out["noise"]
    if p["entries"] < ENTRIES_MIN:
        m.append(f"entries {p['entries']}/72 (< {ENTRIES_MIN})")
    if p["broken"]:
        m.append("hard claims broken (model detection): " + "; ".join(p["broken"]))
    if p["broken_ideal"]:
        m.append("hard claims broken (ideal detection): " + "; ".join(p["broken_ideal"]))
    if noise["phase_claims_held"] < math.ceil(NOISE_PHASES_SHARE * noise["seeds"]):
        m.append(f"phase claims under noise on {noise['phase_claims_held']}/{noise['seeds']} "
                 "seeds")
    bad = [s for s in (1, 3, 4, 5) if not noise["q_e_ci"][s][1] < 0.0]
    if bad:
        m.append(f"noise: LC's Q_e not below no-LC's with a paired 95 % CI in S{bad}")
    bad = [s for s in range(1, 7) if noise["n_uv_mean_difference"][s] > 0.0]
    if bad:
        m.append(f"noise: LC's mean n_uV above no-LC's in S{bad}")
    if info["petri_net"] < PN_MIN:
        m.append(f"Petri net {info['petri_net']:.3f} (< {PN_MIN})")
    if info["petri_net_true_plan"] < TRUE_MIN:
        m.append(f"Petri net with the true plan {info['petri_net_true_plan']:.3f} (< {TRUE_MIN})")
    if info["true_vs_planned"]["below"]:
        m.append("the true plan grasps significantly less than the planned one")
    if info["no_coordination_true_plan"] < NC_TRUE_MIN:
        m.append(f"the uncoordinated true plan {info['no_coordination_true_plan']:.3f} "
                 f"(< {NC_TRUE_MIN})")
    if not info["no_coordination"] < info["petri_net"]:
        m.append("the uncoordinated plan is not below the Petri net")
    m += [f"trivial policy {k} grasps {v:.3f}" for k, v in out["trivial"].items() if v > 0.0]
    m += [f"perturbed references, {k}: {out['perturbed'][k]:.3f} (< {PERTURB_MIN})"
          for h, kind in CHANNELS if out["perturbed"][(k := f"{h} {kind}")] < PERTURB_MIN]
    r = region_summary(out["region"])
    need = math.ceil(REGION_SHARE * r["one_at_a_time"])
    if r["held"] < need or r["held_ideal"] < need:
        m.append(f"the claims hold in {r['held']} (ideal too: {r['held_ideal']}) of "
                 f"{r['one_at_a_time']} one-at-a-time perturbations (< {need})")
    if r["random"] and r["random_held"] < math.ceil(RANDOM_HELD * r["random"]):
        m.append(f"the claims hold in {r['random_held']}/{r['random']} random combinations")
    if r["entries_min"] < ENTRIES_REGION_MIN:
        m.append(f"entries fall to {r['entries_min']} in a perturbation (< {ENTRIES_REGION_MIN})")
    if r["true_below"]:
        m.append("the true plan grasps significantly less in: " + ", ".join(r["true_below"]))
    return m
