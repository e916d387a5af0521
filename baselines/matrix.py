"""A training matrix (algorithms x action modes x seeds) on a process pool or Ray, resumable.

`fluidgrip train-matrix --algos ppo --modes reference residual --seeds 0 1 2 --timesteps N
--out DIR` trains every combination into DIR/<algo>-<mode>_s<seed> with `train.train`, one run
a worker (torch on one thread each). A run is finished when its train.json carries a wall time
and its model.zip exists; the same command skips finished runs and runs the others again. A run
that died (killed, out of memory, a lost Ray node) is moved aside to
`<name>.unfinished-<n>` before it starts again, so nothing it wrote is lost or mixed into the
new run.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator

from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines.wrapping import ACTION_MODES


def run_name(algo: str, mode: str, seed: int, frame_stack: int = 1, dagger: int = 0,
             timesteps: int = 1) -> str:
    """The run's folder; a DAgger clone without RL steps is named for its mode alone."""
    stack = f"-fs{frame_stack}" if frame_stack > 1 else ""
    if dagger and timesteps == 0:
        return f"dagger-{mode}{stack}_s{seed}"
    return f"{algo}-{mode}{stack}" + ("-dagger" if dagger else "") + f"_s{seed}"


def matrix(algos, modes, seeds, timesteps: int, frame_stacks=(1,),
           env_id: str = LATEST, dagger: int = 0) -> list[dict]:
    """The runs of the matrix on `env_id`, in a fixed order; the phase mode needs a
    discrete-action algorithm (PPO, RecurrentPPO), so it is left out for the others. With
    `dagger` rounds every run starts as a DAgger clone of the Petri net (`baselines.dagger`)."""
    from fluidgrip_env.baselines.dagger import check_dagger
    from fluidgrip_env.baselines.train import ALGOS, DISCRETE, MAX_DAGGER_ROUNDS
    from fluidgrip_env.params import check_integer

    check_integer("--dagger", dagger, 0, MAX_DAGGER_ROUNDS)
    check_integer("--timesteps", timesteps, 0 if dagger else 1, 10**10)

    if env_id not in ENV_IDS:
        raise ValueError(f"--env must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    for a in algos:
        if a not in ALGOS:
            raise ValueError(f"--algos: each must be one of {ALGOS}, got {a!r}")
    for m in modes:
        if m not in ACTION_MODES:
            raise ValueError(f"--modes: each must be one of {ACTION_MODES}, got {m!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must be distinct, got {list(seeds)}")
    for k in frame_stacks:
        if not 1 <= int(k) <= 16:
            raise ValueError(f"--frame-stacks: each must be in 1..16, got {k}")
    for m in modes if dagger else ():
        for k in frame_stacks:
            check_dagger(m, int(k))
    runs = [{"name": run_name(a, m, s, int(k), dagger, timesteps), "algo": a, "action_mode": m,
             "seed": int(s), "timesteps": int(timesteps), "frame_stack": int(k),
             "env_id": env_id, "dagger": int(dagger)}
            for a in algos for m in modes if not (m == "phase" and a not in DISCRETE)
            for k in frame_stacks for s in seeds]
    if not runs:
        raise ValueError(f"--algos {' '.join(algos)} x --modes {' '.join(modes)} x --seeds "
                         f"{' '.join(map(str, seeds))} is no run (the phase mode needs --algos "
                         f"{' or '.join(DISCRETE)})")
    return runs


def changed(run_dir: str, run: dict) -> str | None:
    """What differs between the finished run in `run_dir` and the `run` asked for (budget,
    frame stack, hyperparameter file, env, DAgger rounds), or None: a changed run is another
    run."""
    from fluidgrip_env.baselines.train import hyperparams_digest

    with open(os.path.join(run_dir, "train.json")) as fh:
        meta = json.load(fh)
    want = {"timesteps": run["timesteps"], "frame_stack": run.get("frame_stack", 1),
            "env_id": run.get("env_id", LATEST),
            "hyperparams_sha1": hyperparams_digest(run["algo"], None, run["action_mode"]),
            "dagger": run.get("dagger", 0)}
    meta["dagger"] = (meta.get("dagger") or {}).get("rounds", 0)
    for key, value in want.items():
        have = meta.get(key, 1 if key == "frame_stack" else None)
        if have != value:
            return f"{key} {have!r}, asked {value!r}"
    return None


def finished(run_dir: str) -> bool:
    meta = os.path.join(run_dir, "train.json")
    if not (os.path.isfile(meta) and os.path.isfile(os.path.join(run_dir, "model.zip"))):
        return False
    try:
        with open(meta) as fh:
            m = json.load(fh)
    except (OSError, ValueError):
        return False
    return isinstance(m, dict) and m.get("wall_s") is not None


def set_aside(run_dir: str) -> str | None:
    """Move an unfinished run out of the way; returns where it went (None: nothing there)."""
    if not os.path.exists(run_dir):
        return None
    n = 1
    while os.path.exists(f"{run_dir}.unfinished-{n}"):
        n += 1
    dest = f"{run_dir}.unfinished-{n}"
    os.replace(run_dir, dest)
    return dest


def train_one(run: dict, out: str) -> dict:
    """Train one run of the matrix (in a worker); returns its train.json. What an earlier
    attempt left in the run's directory (a Ray retry after a lost worker) is set aside first."""
    from fluidgrip_env.baselines.train import train

    set_aside(os.path.join(out, run["name"]))
    return train(run["algo"], run["timesteps"], run["seed"], os.path.join(out, run["name"]),
                 action_mode=run["action_mode"], progress=False, threads=1,
                 frame_stack=run.get("frame_stack", 1), env_id=run.get("env_id", LATEST),
                 dagger_rounds=run.get("dagger", 0))


def _train_tuple(args) -> dict:
    return train_one(*args)


def _local(todo, out, workers) -> Iterator[dict]:
    workers = min(workers, len(todo))  # no process without a run
    if workers <= 1:
        for run in todo:
            yield train_one(run, out)
        return
    from multiprocessing import get_context

    with get_context("spawn").Pool(workers, maxtasksperchild=1) as pool:
        yield from pool.imap_unordered(_train_tuple, [(r, out) for r in todo])


def _ray(todo, out, workers, address) -> Iterator[dict]:
    from fluidgrip_env.baselines.backends import ray_map

    # a run whose worker dies is retried by Ray on another one
    return ray_map(train_one, [(r, out) for r in todo], workers, address, max_retries=2)


def run_matrix(runs: list[dict], out: str, backend: str = "local", workers: int = 1,
               address: str | None = None, log=print, retrain: bool = False,
               progress=None) -> dict:
    """Train the runs not finished in `out`; returns {"finished": [...], "trained": [...],
    "set_aside": [...]} (run names, and the directories unfinished runs were moved to). A
    finished run trained otherwise than asked (`changed`) is refused, before anything is
    trained, or with `retrain` set aside and trained again. `log` gets a line as training
    starts and as each run ends; `progress(k, n)` the runs trained so far of those to train."""
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend must be 'local' or 'ray', got {backend!r}")
    os.makedirs(out, exist_ok=True)
    out = os.path.abspath(out)
    stale = {r["name"]: why for r in runs if finished(os.path.join(out, r["name"]))
             and (why := changed(os.path.join(out, r["name"]), r)) is not None}
    if stale and not retrain:
        name, why = next(iter(stale.items()))
        raise ValueError(f"{out}/{name} was trained otherwise ({why}) and {len(stale)} run(s) "
                         "in all; pass --retrain to set them aside and train them again, or "
                         "name another --out")
    done = [r["name"] for r in runs if r["name"] not in stale
            and finished(os.path.join(out, r["name"]))]
    todo = [r for r in runs if r["name"] not in done]
    moved = [d for r in todo if (d := set_aside(os.path.join(out, r["name"]))) is not None]
    for name in done:
        log(f"{name}: finished, kept")
    for d in moved:
        log(f"{os.path.basename(d)}: set aside (unfinished, or trained otherwise)")
    if todo:
        steps = sum(r["timesteps"] for r in todo)
        log(f"training {len(todo)} run{'s' if len(todo) > 1 else ''} ({steps} env-steps in all) "
            f"on {min(workers, len(todo))} {'Ray ' if backend == 'ray' else ''}worker"
            f"{'s' if min(workers, len(todo)) > 1 else ''}; {len(done)} finished, kept")
    if progress is not None:
        progress(0, len(todo))
    stream = _local(todo, out, workers) if backend == "local" else _ray(todo, out, workers,
                                                                        address)
    trained = []
    for meta in stream:
        name = run_name(meta["algo"], meta["action_mode"], meta["seed"],
                        meta.get("frame_stack") or 1, (meta.get("dagger") or {}).get("rounds", 0),
                        meta["timesteps"])
        trained.append(name)
        d = meta.get("dagger")
        log(f"{name}: " + (f"cloned by DAgger in {d['wall_s']:.0f} s, " if d else "")
            + f"trained {meta.get('timesteps_run', meta['timesteps'])} steps in "
              f"{meta['wall_s']:.0f} s ({len(trained)} of {len(todo)})")
        if progress is not None:
            progress(len(trained), len(todo))
    return {"finished": done, "trained": trained, "set_aside": moved}
