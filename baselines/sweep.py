"""Success maps over the perturbation space (`fluidgrip sweep`).

A sweep is the product of the policies and a grid of objects (radius, x, y in cm at this edge, the
radial stiffness k_r in N/m). Every (policy, cell) is one episode from reset seed `seed`, run with
`run_episode` like `fluidgrip evaluate`, so a cell holding a Table II object gives that scenario's
result exactly. Cells are grouped into tasks; a task runs in a worker process (local backend) or
as a Ray task (ray backend) and returns plain rows. The driver stores each task's rows in the
directory's results store (`results_store.py`: SQLite, one writer, one row per cell) as tasks
finish, so an interrupted sweep keeps what it finished and a rerun with the same `--out` runs only
the cells that are missing. Results do not depend on the backend, the worker count or the order in
which tasks finish: each episode starts from its own seeded reset. An episode whose plant left its
physical bounds is stored as `failed` and kept out of every mean.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines.results_store import CSV, DB, SPEC, ResultsStore, read_csv
from fluidgrip_env.baselines.specs import resolve

CM = 0.01
AXES = ("radius_cm", "x_cm", "y_cm", "stiffness")
# Defaults: the radius and x ranges around the planned object (y = 4.75 cm, k_r nominal).
DEFAULT_AXES = {"radius_cm": "0.8:2.6:10", "x_cm": "-1.0:1.0:10", "y_cm": "4.75",
                "stiffness": "1000"}
# Accepted ranges: ObjectParams' own (radius 0-10 cm, |x|, |y| <= 50 cm, k_r 10-1e5 N/m).
AXIS_RANGES = {"radius_cm": (0.0, 10.0), "x_cm": (-50.0, 50.0), "y_cm": (-50.0, 50.0),
               "stiffness": (10.0, 1e5)}
MAX_POINTS = 10_000
# episodes of one sweep (policies x cells): ~1 day on 2 cores at ~0.1 s an episode
MAX_EPISODES = 1_000_000


def parse_axis(name: str, text: str) -> tuple[float, ...]:
    """`a:b:N` (N evenly spaced values from a to b, both included), `v` or `v1,v2,...`."""
    lo, hi = AXIS_RANGES[name]
    flag = "--" + name.replace("_", "-")
    parts = text.split(":")
    try:
        if len(parts) == 3:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        elif len(parts) == 1:
            values = tuple(float(v) for v in text.split(","))
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f"{flag} must be 'a:b:N', a value or a comma list, got {text!r}") from None
    if len(parts) == 3:
        if not 1 <= n <= MAX_POINTS:
            raise ValueError(f"{flag}: the number of points must be 1..{MAX_POINTS}, got {n}")
        values = tuple(float(v) for v in np.linspace(a, b, n))
    for v in values:
        inside = math.isfinite(v) and lo <= v <= hi and not (name == "radius_cm" and v <= 0.0)
        if not inside:
            bounds = f"({lo}, {hi}]" if name == "radius_cm" else f"[{lo}, {hi}]"
            raise ValueError(f"{flag}: every value must lie in {bounds}, got {v!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{flag}: values repeat in {text!r}")
    return values


@dataclass(frozen=True)
class Cell:
    """One object of the grid, in the CLI's units (cm, N/m)."""

    radius_cm: float
    x_cm: float
    y_cm: float
    stiffness: float

    def key(self) -> tuple[float, ...]:
        # the store keeps the floats exactly, so a resumed sweep recognises its cells bit for bit
        return tuple(float(getattr(self, a)) for a in AXES)

    def object(self):
        from fluidgrip_env.params import ObjectParams

        return ObjectParams(radius=self.radius_cm * CM, position=(self.x_cm * CM, self.y_cm * CM),
                            stiffness=self.stiffness)


def grid(axes: dict[str, tuple[float, ...]]) -> list[Cell]:
    return [Cell(r, x, y, k) for k in axes["stiffness"] for y in axes["y_cm"]
            for r in axes["radius_cm"] for x in axes["x_cm"]]


def run_task(policy: str, cells: list[Cell], seed: int, env_kwargs: dict,
             model: dict | None = None, env_id: str = LATEST) -> list[dict]:
    """Evaluate `policy` on each cell (`model`: how a saved model loads, evaluate's); the unit
    of work of both backends (a pure function)."""
    from fluidgrip_env.baselines.evaluate import make_env, make_policy, policy_env, run_episode
    from fluidgrip_env.envs.fluidgrip import ObjectOverlapError

    rows = []
    for cell in cells:
        row = {"policy": policy, **{a: getattr(cell, a) for a in AXES}}
        try:
            base = make_env(cell.object(), env_id, **env_kwargs)
        except ObjectOverlapError:
            # An object that a finger already touches at rest is no grasping task: marked, kept
            # in the file so that resuming does not retry it, drawn grey in the maps.
            rows.append({**row, "status": "overlap"})
            continue
        env = policy_env(policy, base, model)
        rec, _ = run_episode(env, make_policy(policy, env, model), seed=seed)
        base.close()
        if "failure" in rec:
            # the plant left its physical bounds: no figures to average
            rows.append({**row, "status": "failed", "failure": rec["failure"]})
            continue
        rows.append({**row, "status": "ok", "phases": " ".join(map(str, rec["phases"])),
                     "is_success": int(rec["is_success"]), "phase2": int(2 in rec["phases"]),
                     "phase3_not_reached": int(rec["phase3_not_reached"]),
                     "n_uv": rec["n_uv"], "n_up": rec["n_up"], "q_e": rec["q_e"],
                     "dx_cm": rec["dx_cm"], "dy_cm": rec["dy_cm"],
                     "movement_cm": rec["dx_cm"] + rec["dy_cm"],
                     "push_impulse_ns": rec["push_impulse_ns"], "return": rec["return"]})
    return rows


def row_key(row: dict) -> tuple:
    return (row["policy"], *Cell(*(row[a] for a in AXES)).key())


def read_results(path: str) -> list[dict]:
    """The rows of a sweep: `path` is its directory (or its results.sqlite), or an exported
    results.csv (a malformed line is an error naming it)."""
    if os.path.isdir(path) or path.endswith(".sqlite"):
        out = path if os.path.isdir(path) else os.path.dirname(path) or "."
        with ResultsStore(out) as store:
            return store.rows()
    return read_csv(path)


def chunks(policies: list[str], cells: list[Cell], size: int) -> list[tuple[str, list[Cell]]]:
    return [(p, cells[i:i + size]) for p in policies for i in range(0, len(cells), size)]


def _task_tuple(args) -> list[dict]:
    return run_task(*args)


def _local(tasks, seed, env_kwargs, workers, model, env_id) -> Iterator[list[dict]]:
    workers = min(workers, len(tasks))  # no process without a task
    if workers <= 1:
        for policy, cells in tasks:
            yield run_task(policy, cells, seed, env_kwargs, model, env_id)
        return
    from multiprocessing import get_context

    # spawn: no fork of a driver that may hold threads (numba, torch)
    pool = get_context("spawn").Pool(workers)
    try:
        yield from pool.imap_unordered(_task_tuple, [(p, c, seed, env_kwargs, model, env_id)
                                                     for p, c in tasks])
        pool.close()
    finally:
        # on Ctrl-C or an error the workers are stopped at once; what the running tasks would
        # have returned is lost, and a rerun with the same --out redoes just those cells
        pool.terminate()
        pool.join()


def _ray(tasks, seed, env_kwargs, workers, address, model, env_id) -> Iterator[list[dict]]:
    from fluidgrip_env.baselines.backends import ray_map

    return ray_map(run_task, [(p, c, seed, env_kwargs, model, env_id) for p, c in tasks],
                   workers, address)


def sweep(policies: list[str], axes: dict[str, tuple[float, ...]], out: str, seed: int = 0,
          env_kwargs: dict | None = None, backend: str = "local", workers: int | None = None,
          address: str | None = None, chunk: int | None = None,
          progress: Callable[[int, int], object] | None = None,
          model: dict | None = None, env_id: str = LATEST) -> dict:
    """Run every missing (policy, cell) of `env_id`; returns counts and the wall time of this
    run. Every argument is checked before anything is written. `model`: how the saved models
    load (evaluate's); a store keeps the options and the env id it was swept with."""
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if env_id not in ENV_IDS:
        raise ValueError(f"--env must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    if not policies:
        raise ValueError("at least one --policy is needed")
    if len(set(policies)) != len(policies):
        raise ValueError(f"--policy repeats: {policies}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {seed!r}")
    if workers is None:
        workers = os.cpu_count() or 1
    if not 1 <= workers <= 4096:
        raise ValueError(f"--workers must be in 1..4096, got {workers}")
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    n_cells = math.prod(len(axes[a]) for a in AXES)
    if n_cells * len(policies) > MAX_EPISODES:
        raise ValueError(f"the grid asks for {n_cells} cells x {len(policies)} policies = "
                         f"{n_cells * len(policies)} episodes; at most {MAX_EPISODES} a sweep")
    for p in policies:
        resolve(p, (model or {}).get("action_mode"))  # a one-line error for what names none
    env_kwargs = env_kwargs or {}
    model = {k: v for k, v in (model or {}).items() if v is not None}
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"--out {out} is a file, not a directory")
    if not os.path.isfile(os.path.join(out, DB)) and any(
            os.path.exists(os.path.join(out, f)) for f in (CSV, SPEC)):
        raise ValueError(f"--out {out} holds a sweep of an earlier release ({CSV} without "
                         f"{DB}); use another --out")
    with ResultsStore(out, write=True) as store:
        store.check_spec({"env_id": env_id, "seed": int(seed), "env_kwargs": env_kwargs,
                          "policies": policies, "axes": {a: list(v) for a, v in axes.items()},
                          "model": model}, fixed=("env_id", "seed", "env_kwargs", "model"))
        done = store.keys()
        cells = grid(axes)
        per_policy = {p: [c for c in cells if (p, *c.key()) not in done] for p in policies}
        n_todo = sum(len(v) for v in per_policy.values())
        # ~8 tasks per worker balance the load and keep the loss of an interruption small
        size = chunk or max(1, min(32, math.ceil(n_todo / (8 * workers))))
        tasks = [t for p in policies for t in chunks([p], per_policy[p], size)]
        t0 = time.perf_counter()
        finished = 0
        try:
            stream = (_local(tasks, seed, env_kwargs, workers, model, env_id)
                      if backend == "local"
                      else _ray(tasks, seed, env_kwargs, workers, address, model, env_id))
            for rows in stream:
                store.add(rows)
                finished += len(rows)
                if progress is not None:
                    progress(finished, n_todo)
        finally:
            # also on Ctrl-C or an error: the exports show every stored row
            path = store.export()
        wall = time.perf_counter() - t0
    return {"cells": len(cells), "policies": len(policies), "skipped": len(cells) * len(policies)
            - n_todo, "ran": finished, "wall_s": wall, "results": path,
            "store": os.path.join(out, DB)}


def select(rows: list[dict], policies: list[str], axes: dict[str, tuple[float, ...]]) -> list[dict]:
    """The rows of this grid and these policies (a results file may hold a larger sweep)."""
    wanted = {(p, *c.key()) for p in policies for c in grid(axes)}
    return [r for r in rows if row_key(r) in wanted]


def load_maps(rows: list[dict], axes: dict[str, tuple[float, ...]] | None = None) -> dict:
    """Rows arranged as arrays over (radius, x) for each (policy, y, stiffness) slice.

    Returns {(policy, y_cm, stiffness): {"radius_cm", "x_cm", metric: 2-D array}}, NaN where a
    cell is missing, overlaps a finger or failed (`failed` marks the last)."""
    out = {}
    slices = sorted({(r["policy"], r["y_cm"], r["stiffness"]) for r in rows},
                    key=lambda s: (s[0], s[1], s[2]))
    for pol, y, k in slices:
        sel = [r for r in rows if (r["policy"], r["y_cm"], r["stiffness"]) == (pol, y, k)]
        # sorted, whatever order the grid was given in: the maps need monotonic axes
        radii = sorted({r["radius_cm"] for r in sel} if axes is None else axes["radius_cm"])
        xs = sorted({r["x_cm"] for r in sel} if axes is None else axes["x_cm"])
        ir = {v: i for i, v in enumerate(radii)}
        ix = {v: i for i, v in enumerate(xs)}
        m = {"radius_cm": np.array(radii), "x_cm": np.array(xs), "phases": {}}
        for key in ("is_success", "phase2", "q_e", "n_uv", "movement_cm", "overlap", "failed"):
            m[key] = np.full((len(radii), len(xs)), np.nan)
        for r in sel:
            if r["radius_cm"] not in ir or r["x_cm"] not in ix:
                continue
            i, j = ir[r["radius_cm"]], ix[r["x_cm"]]
            m["overlap"][i, j] = float(r["status"] == "overlap")
            m["failed"][i, j] = float(r["status"] == "failed")
            if r["status"] != "ok":
                continue
            for key in ("is_success", "phase2", "q_e", "n_uv", "movement_cm"):
                m[key][i, j] = r[key]
            m["phases"][(i, j)] = r["phases"]
        out[(pol, y, k)] = m
    return out
