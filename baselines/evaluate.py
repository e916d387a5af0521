"""One evaluation path for every policy (scripted or SB3): run episodes, collect the metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from fluidgrip_env import LATEST  # importing the package registers the ids
from fluidgrip_env.baselines.specs import resolve
from fluidgrip_env.envs.info import object_info
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.versions import with_time_limit

RECORD_KEYS = ("phases", "n_up", "n_uv", "dx_cm", "dy_cm", "q_e", "q_e_angle", "q_e_torque",
               "push_impulse_ns", "push_undetected_ns", "is_success", "phases_complete",
               "held_samples", "released", "moved_cm", "phase3_not_reached", "return")


def make_env(scenario, env_id: str = LATEST, **kwargs):
    return gym.make(env_id, scenario=scenario, **with_time_limit(kwargs))


def make_policy(name, env, model: dict | None = None):
    """A policy for `env` from any SPEC (`specs.resolve`: a scripted name, a run folder, a model
    zip, an RL Zoo folder, module:attr, or a Python policy); `model`: the options of
    `sb3_models.load_model` (action_mode, vecnormalize)."""
    spec = resolve(name, (model or {}).get("action_mode"))
    return spec.build(env, model)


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
    record["object"] = object_info(env.unwrapped.object)
    if "failure" in info:
        record["failure"] = info["failure"]
        record["k"] = env.unwrapped.k
    return record, env.unwrapped.history()


def evaluate(policies, scenarios, seed: int = 0, env_kwargs: dict | None = None,
             keep_history: bool = False, model: dict | None = None, env_id: str = LATEST):
    """Run every policy (any SPEC of `specs.resolve`, or a Python policy) on every scenario
    (1-6 or ObjectParams) of `env_id`; returns a list of records. `model`: how to load the
    saved models among them (`make_policy`). Every policy is resolved before any episode runs;
    a saved model is loaded once."""
    env_kwargs = env_kwargs or {}
    specs = [resolve(p, (model or {}).get("action_mode")) for p in policies]
    loaded: dict[int, object] = {}
    records = []
    for sc in scenarios:
        obj = SCENARIOS[sc] if isinstance(sc, int) else sc
        base = make_env(obj, env_id, **env_kwargs)
        for n, spec in enumerate(specs):
            env = spec.env_for(base)
            if spec.kind != "model":
                policy = spec.build(env, model)
            else:  # the network and its statistics do not depend on the object: load it once
                if n not in loaded:
                    loaded[n] = spec.build(env, model)
                policy = loaded[n]
            rec, hist = run_episode(env, policy, seed=seed)
            rec = {"policy": spec.text if isinstance(policies[n], str) else spec.group,
                   "scenario": sc if isinstance(sc, int) else "custom", **rec}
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


def policy_env(name, env, model: dict | None = None):
    """The env as a policy sees it: a trained model's with the wrappers of its run record
    (`sb3_models.run_record`: the train.json in its zip or beside it)."""
    return resolve(name, (model or {}).get("action_mode")).env_for(env)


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
