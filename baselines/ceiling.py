"""How much success is there to gain? A privileged reference line above every coordination.

A coordination sees only what the gripper knows; its plan w_r was made for the planned object.
The privileged runs are given the true object: the plan is made anew for it
(`planned_object=` the true object), and the Petri net or the plan run on that. Per object the
ceiling is reached where any run grasps it, privileged or not: it bounds from below what a
coordination could reach given the plant, and it is a reference line, not a baseline to beat.
Each policy's success is reported as the fraction of the gap from the plan to the ceiling that
it closes; the objects that no run grasps are listed.
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env import LATEST
from fluidgrip_env.baselines.evaluate import make_env, make_policy, run_episode
from fluidgrip_env.envs.info import object_info

# the runs per object: (name, policy, privileged: the plan made for the true object)
RUNS = (("petri-net", "petri-net", False), ("no-coordination", "no-coordination", False),
        ("petri-net, true plan", "petri-net", True),
        ("no-coordination, true plan", "no-coordination", True))


def random_objects(seeds, env_id: str = LATEST, **env_kwargs) -> list:
    """The random objects that `reset(seed=s)` draws, one per seed (the distribution of
    `scenario="random"`)."""
    env = make_env("random", env_id, **env_kwargs)
    objects = []
    for s in seeds:
        env.reset(seed=int(s))
        objects.append(env.unwrapped.object)
    env.close()
    return objects


def object_runs(obj, seed: int, env_id: str = LATEST) -> dict:
    """Success of every run of RUNS on `obj` (reset seed `seed`); {name: bool}."""
    out = {}
    for name, policy, privileged in RUNS:
        env = make_env(obj, env_id, **({"planned_object": obj} if privileged else {}))
        rec, _ = run_episode(env, make_policy(policy, env), seed=seed)
        out[name] = bool(rec["is_success"])
        env.close()
    return out


def true_plan_wins(seeds, env_id: str = LATEST, **env_kwargs) -> list[bool]:
    """Per reset seed: whether the Petri net grasps its random object with the plan made for the
    true object (RUNS' "petri-net, true plan"), in the env `env_id` made with `env_kwargs`."""
    wins = []
    for s, obj in zip(seeds, random_objects(seeds, env_id, **env_kwargs), strict=True):
        env = make_env(obj, env_id, planned_object=obj, **env_kwargs)
        wins.append(bool(run_episode(env, make_policy("petri-net", env), seed=int(s))[0]
                         ["is_success"]))
        env.close()
    return wins


def summarise(wins: dict[str, list[bool]], objects: list, seeds: list[int]) -> dict:
    """The ceiling (per object: any run), each run's success and the fraction of the plan's
    gap to the ceiling it closes, and the objects nothing grasps."""
    names = list(wins)
    table = np.array([wins[n] for n in names], dtype=bool)
    ceiling = table.any(axis=0)
    plan = float(np.mean(wins["no-coordination"]))
    top = float(ceiling.mean())
    gap = top - plan
    runs = {n: {"success": float(np.mean(wins[n])),
                "gap_closed": (float(np.mean(wins[n])) - plan) / gap if gap > 0 else float("nan")}
            for n in names}
    nothing = [{"seed": int(s), **object_info(o)}
               for s, o, hit in zip(seeds, objects, ceiling, strict=True) if not hit]
    privileged = {name for name, _, p in RUNS if p}
    plain = table[[i for i, n in enumerate(names) if n not in privileged]].any(axis=0)
    return {"objects": len(objects), "ceiling": top, "runs": runs,
            "only_privileged": int((ceiling & ~plain).sum()), "nothing_grasps": nothing}
