"""One evaluation path for every policy (scripted or SB3): run episodes, collect the metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import fluidgrip_env  # noqa: F401  (registers the ids)
from fluidgrip_env.scenarios import SCENARIOS, paper_tables

RECORD_KEYS = ("phases", "n_up", "n_uv", "dx_cm", "dy_cm", "q_e", "q_e_angle", "q_e_torque",
               "push_impulse_ns", "push_undetected_ns", "is_success", "phases_complete",
               "held_samples", "released", "moved_cm", "phase3_not_reached", "return")
SCRIPTED = ("petri-net", "no-coordination")


def make_env(scenario, **kwargs):
    return gym.make("FluidGrip-v2", scenario=scenario, **kwargs)


# an entry of Tables III/IV agrees with the paper within these: counts and Q_e within a factor
# of FACTOR, movements within MOVE_CM, the phases equal
FACTOR = 2.0
MOVE_CM = 0.25
# (our record's key, the paper's key, "ratio" or "difference" or "equal")
PAPER_ENTRIES = (("n_up", "n_up", "ratio"), ("n_uv", "n_uv", "ratio"),
                 ("dx_cm", "dx", "difference"), ("dy_cm", "dy", "difference"),
                 ("q_e", "Q_e", "ratio"), ("phases", "phases", "equal"))


def make_policy(name: str, env):
    """A policy by name ('petri-net', 'no-coordination') or a path to a saved SB3 model."""
    from fluidgrip_env.baselines.policies import NoCoordination, PetriNetCoordination

    if name == "petri-net":
        return PetriNetCoordination(env)
    if name == "no-coordination":
        return NoCoordination(env)
    from fluidgrip_env.baselines.sb3_models import load_model

    return load_model(name, env)


def run_episode(env, policy, seed: int | None = None, options: dict | None = None):
    """Roll out one episode; returns (record, history). `policy` has SB3's predict()."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset(info)
    start = True
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]), deterministic=True)
        start = False
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    record = {k: info[k] for k in RECORD_KEYS}
    record["object"] = env.unwrapped._object_info()
    if "failure" in info:
        record["failure"] = info["failure"]
        record["k"] = env.unwrapped.k
    return record, env.unwrapped.history()


def evaluate(policies, scenarios, seed: int = 0, env_kwargs: dict | None = None,
             keep_history: bool = False):
    """Run every policy on every scenario (1-6 or ObjectParams); returns a list of records."""
    env_kwargs = env_kwargs or {}
    records = []
    for sc in scenarios:
        obj = SCENARIOS[sc] if isinstance(sc, int) else sc
        base = make_env(obj, **env_kwargs)
        for name in policies:
            env = policy_env(name, base)
            policy = make_policy(name, env)
            rec, hist = run_episode(env, policy, seed=seed)
            rec = {"policy": name, "scenario": sc if isinstance(sc, int) else "custom", **rec}
            if keep_history:
                rec["_history"] = hist
                rec["_plan"] = env.unwrapped.plan
                rec["_key_times"] = key_times(env.unwrapped, hist, policy)
                u = env.unwrapped
                rec["_fingers"] = [f.name for f in u.params.fingers]
                rec["_joints"] = [f"{f.name} j{j + 1}" for f in u.params.fingers
                                  for j in range(len(f.joints))]
                rec["_participating"] = [rec["_fingers"][i] for i in u.part_fingers]
            records.append(rec)
        base.close()
    return records


def policy_env(name: str, env):
    """The env as a policy sees it: phase-action models get the phase interface."""
    if name in SCRIPTED:
        return env
    from fluidgrip_env.baselines.sb3_models import sidecar

    meta = sidecar(name).get("train", {})
    if meta.get("action_mode") == "phase":
        from fluidgrip_env.envs.wrappers import PhaseActionWrapper

        return PhaseActionWrapper(env)
    if meta.get("action_mode") == "residual":
        from fluidgrip_env.baselines.residual import DEFAULT_SCALE, ResidualActionWrapper

        return ResidualActionWrapper(env, meta.get("residual_scale") or DEFAULT_SCALE)
    return env


def key_times(env, hist, policy=None) -> dict:
    """Key samples of Fig. 3 for one episode: plan times, and the real ones from the contacts."""
    plan = env.plan
    contact = hist["contact"]
    phase = hist["phase"]
    out = {"k_pc": int(plan.k_pc.min()), "k_pde": int(plan.k_pde.min())}
    first = [int(np.argmax(contact[:, i])) + 1 if contact[:, i].any() else None
             for i in range(contact.shape[1])]
    out["k_rc"] = first
    all3 = np.nonzero(np.all(phase == 3, axis=1))[0]
    all5 = np.nonzero(np.all(phase == 5, axis=1))[0]
    out["k_sp3"] = int(all3[0]) + 1 if all3.size else None
    out["k_sp5"] = int(all5[0]) + 1 if all5.size else None
    return out


def claim_verdicts(records) -> list[tuple[str, bool | None, str]]:
    """The claims of tables.json (and the push-impulse proxy), judged on our records."""
    by = {(r["policy"], r["scenario"]): r for r in records}

    def have(*keys):
        return all(k in by for k in keys)

    def complete(r):
        return {1, 3, 5} <= set(r["phases"])

    out = []
    lc, nc = "petri-net", "no-coordination"
    if have(*[(lc, s) for s in (1, 3, 4, 5, 6)]):
        ok = all(complete(by[(lc, s)]) for s in (1, 3, 4, 5, 6)) and all(
            2 in by[(lc, s)]["phases"] for s in (5, 6))
        out.append(("With LC, scenarios 1, 3-6 reach phases 1, 3, 5; 5 and 6 pass through phase 2",
                    ok, ", ".join(f"S{s} {by[(lc, s)]['phases']}" for s in (1, 3, 4, 5, 6))))
    if have(*[(nc, s) for s in (1, 3, 4, 5, 6)]):
        base = all(complete(by[(nc, s)]) for s in (1, 3, 4))
        inc = all(not complete(by[(nc, s)]) for s in (5, 6))
        detail = ", ".join(f"S{s} {by[(nc, s)]['phases']}" for s in (1, 3, 4, 5, 6))
        if base and not inc:
            detail += (" -- not reproduced for 5 and 6: with one policy-independent monitor the "
                       "early finger pushes the object into the other one and the plan's common "
                       "release reaches phase 5 (docs/model.md)")
        out.append(("Without LC only 1, 3, 4 reach 1, 3, 5; 5 and 6 stay incomplete",
                    base and inc, detail))
    if have((lc, 2), (nc, 2)):
        ok = all(sorted(set(by[(p, 2)]["phases"])) == [1] and by[(p, 2)]["phase3_not_reached"]
                 for p in (lc, nc))
        out.append(("Scenario 2 reaches phase 1 only, reported as 'phase 3 not reached'", ok,
                    f"LC {by[(lc, 2)]['phases']}, no LC {by[(nc, 2)]['phases']}"))
    pairs = [s for s in range(1, 7) if have((lc, s), (nc, s))]
    if pairs:
        q = all(by[(lc, s)]["q_e"] < by[(nc, s)]["q_e"] for s in pairs)
        v = all(by[(lc, s)]["n_uv"] <= by[(nc, s)]["n_uv"] for s in pairs)
        out.append(("LC lowers Q_e in every scenario and never raises n_uV", q and v,
                    "; ".join(f"S{s} Q_e {by[(lc, s)]['q_e']:.2f}/{by[(nc, s)]['q_e']:.2f} "
                              f"n_uV {by[(lc, s)]['n_uv']}/{by[(nc, s)]['n_uv']}" for s in pairs)))
    pushes = [s for s in (5, 6) if have((lc, s), (nc, s))]
    if pushes:
        ok = all(by[(lc, s)]["push_impulse_ns"] < 0.5 * by[(nc, s)]["push_impulse_ns"]
                 for s in pushes)
        out.append(("Push impulse before all fingers touch: LC < half of no LC (5, 6)", ok,
                    "; ".join(f"S{s} {by[(lc, s)]['push_impulse_ns'] * 1e3:.1f}/"
                              f"{by[(nc, s)]['push_impulse_ns'] * 1e3:.1f} mN s, of which "
                              f"{by[(lc, s)]['push_undetected_ns'] * 1e3:.1f}/"
                              f"{by[(nc, s)]['push_undetected_ns'] * 1e3:.1f} before the first "
                              "contact was detected (no policy can act on it)" for s in pushes)))
    return out


def paper_row(policy: str, scenario) -> dict | None:
    t = paper_tables()
    key = "table_III_with_coordination" if policy == "petri-net" else \
        "table_IV_without_coordination" if policy == "no-coordination" else None
    if key is None or not isinstance(scenario, int):
        return None
    return t[key].get(str(scenario))


def paper_comparison(record) -> dict | None:
    """Per Table III/IV entry: ours, the paper's, their ratio (or difference) and whether it is
    within the tolerance (FACTOR, MOVE_CM, phases equal); None off the paper's runs."""
    p = paper_row(record["policy"], record["scenario"])
    if p is None:
        return None
    out = {}
    for ours_key, key, kind in PAPER_ENTRIES:
        ours, theirs = record[ours_key], p[key]
        if kind == "ratio":
            ratio = ours / theirs
            out[key] = {"ours": ours, "paper": theirs, "ratio": ratio,
                        "within": 1.0 / FACTOR <= ratio <= FACTOR}
        elif kind == "difference":
            out[key] = {"ours": ours, "paper": theirs, "difference": ours - theirs,
                        "within": abs(ours - theirs) <= MOVE_CM}
        else:
            out[key] = {"ours": list(ours), "paper": list(theirs),
                        "within": list(ours) == list(theirs)}
        if "failure" in record:
            out[key]["within"] = False  # a failed episode agrees with nothing
    return out


def paper_agreement(records) -> tuple[int, int]:
    """(entries within tolerance, entries compared) over the records of the paper's runs."""
    within = total = 0
    for r in records:
        c = paper_comparison(r)
        if c is not None:
            within += sum(e["within"] for e in c.values())
            total += len(c)
    return within, total
