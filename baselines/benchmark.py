"""Benchmark learned agents against the scripted baselines (`fluidgrip benchmark`).

Every policy -- Petri net, plan, each trained model -- goes through `evaluate()` on (a) the six
Table II scenarios and (b) a held-out set of random objects drawn from env seeds that training
never uses (training draws from seeds near its own seed; its evaluation callback from 1e6 + seed;
the benchmark from 2e6 on). Results are aggregated per policy group with 95 % confidence
intervals across training seeds (Student t); a group with one member (the scripted policies) gets
its interval across objects instead. Beside them, the paired verdicts against the Petri net on the
same held-out objects (`paired.py`: McNemar for success, paired CIs for Q_e, movement, n_uV).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.paired import compare, format_paired
from fluidgrip_env.baselines.results_store import atomic_write, save_figure
from fluidgrip_env.baselines.specs import SCRIPTED, check_labels, resolve, run_group

__all__ = ["BenchmarkResult", "compare_policies", "resolve_policies", "run_benchmark",
           "run_group"]

BENCH_SEED = 2_000_000
METRICS = ("success", "failed", "phase2", "q_e", "n_uv", "n_up", "movement_cm", "return")
PROPORTIONS = ("success", "failed", "phase2")  # fractions of episodes: Wilson intervals
TITLES = {"success": "success rate", "failed": "failed (left the physical bounds)",
          "phase2": "episodes with a phase 2 (waiting)", "q_e": "Q_e (control deviation)",
          "n_uv": "n_uV (valve switchings)", "n_up": "n_uP (pump reversals)",
          "movement_cm": "object movement dx + dy, cm", "return": "return"}
# what a benchmark writes into its --out
OUTPUTS = ("records.csv", "summary.csv", "summary.md", "paired.csv", "benchmark.json", "bars.png",
           "learning_curves.png")


def default_out(root: str = "runs") -> str:
    """A new folder for a benchmark that names none: runs/benchmark-<UTC time>[-n], never a
    folder of committed results."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    path = os.path.join(root, f"benchmark-{stamp}")
    n = 1
    while os.path.exists(path):
        n += 1
        path = os.path.join(root, f"benchmark-{stamp}-{n}")
    return path


def check_out(out: str, overwrite: bool) -> None:
    """ValueError where `out` holds a benchmark's results and `overwrite` was not asked."""
    held = [f for f in OUTPUTS if os.path.exists(os.path.join(out, f))]
    if held and not overwrite:
        raise ValueError(f"--out {out} holds the results of a benchmark ({', '.join(held)}); "
                         "pass --overwrite to replace them, or name another --out")


def resolve_policies(policies: list, env_id: str = LATEST,
                     action_mode: str | None = None) -> list:
    """Every policy's `specs.PolicySpec`, checked before anything is run or written: each one
    exists and is no scripted baseline (those always run), no two share a label, and every
    saved model was trained on `env_id`."""
    if env_id not in ENV_IDS:
        raise ValueError(f"--env must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    specs = [resolve(p, action_mode) for p in policies]
    for s in specs:
        if s.kind == "scripted":
            raise ValueError(f"--policy {s.text}: the scripted baselines ({', '.join(SCRIPTED)}) "
                             "are benchmarked always; name only the other policies")
        trained_on = s.record.get("env_id", env_id)
        if trained_on != env_id:
            raise ValueError(f"--policy {s.text} was trained on {trained_on}, not {env_id}; "
                             f"benchmark it with --env {trained_on}")
    check_labels([resolve(n) for n in SCRIPTED] + specs)
    return specs


def wilson(k: float, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of k successes in n trials (within [0, 1])."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def heldout_objects(n: int, start: int = BENCH_SEED):
    from fluidgrip_env import FluidGripEnv

    env = FluidGripEnv(scenario="random")
    objs = []
    for i in range(n):
        env.reset(seed=start + i)
        objs.append(env.object)
    return objs


def flatten(rec: dict, group: str, member: str, subset: str, index: int = 0) -> dict:
    """One benchmark row; `index`: the object's place in its set, which pairs the policies'
    episodes. An episode whose plant left its physical bounds (`failure`) counts as no success
    and `failed`; its other figures are NaN, outside every mean."""
    row = {"group": group, "member": member, "set": subset, "object": index,
           "scenario": rec["scenario"],
           "success": float(rec["is_success"]), "failed": float("failure" in rec),
           "phase2": float(2 in rec["phases"]), "q_e": rec["q_e"], "n_uv": rec["n_uv"],
           "n_up": rec["n_up"], "movement_cm": rec["dx_cm"] + rec["dy_cm"],
           "return": rec["return"], "phases": " ".join(map(str, rec["phases"]))}
    if "failure" in rec:
        row.update({m: float("nan") for m in METRICS if m not in ("success", "failed")})
    return row


def t975(dof: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def aggregate(rows: list[dict]) -> list[dict]:
    """Per (group, set): mean and 95 % CI half-width of every metric.

    Members (training seeds) are averaged over their episodes first; the CI is across members
    when there are >= 2, else across that member's episodes."""
    out = []
    keys = sorted({(r["group"], r["set"]) for r in rows})
    for group, subset in keys:
        sel = [r for r in rows if r["group"] == group and r["set"] == subset]
        members = sorted({r["member"] for r in sel})
        row = {"group": group, "set": subset, "members": len(members), "episodes": len(sel)}
        for m in METRICS:
            # NaN: a failed episode's figure, outside the mean
            if len(members) >= 2:
                vals = np.array([_mean([r[m] for r in sel if r["member"] == mem])
                                 for mem in members])
            else:
                vals = np.array([r[m] for r in sel], dtype=float)
            vals = vals[np.isfinite(vals)]
            n = len(vals)
            mean = float(vals.mean()) if n else float("nan")
            half = float(t975(n - 1) * vals.std(ddof=1) / math.sqrt(n)) if n >= 2 else float("nan")
            row[m] = mean
            row[m + "_ci"] = half
        out.append(row)
    return out


def _mean(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


class EvalTask(NamedTuple):
    """One policy on one set of a benchmark: `what` is a list of scenarios, or (n, seed) for
    held-out objects evaluated in batches; `policy` a SPEC (sent to workers) or a Python
    policy (run in this process)."""

    policy: Any
    group: str
    member: str
    subset: str
    what: Any
    env_id: str
    model: dict | None


def _task(task: EvalTask) -> list[dict]:
    spec = resolve(task.policy, (task.model or {}).get("action_mode"))
    if isinstance(task.what, tuple):
        from fluidgrip_env.baselines.batched import batched_records

        recs = batched_records(spec, *task.what, env_id=task.env_id, model=task.model)
    else:
        recs = evaluate([spec], task.what, seed=0, env_id=task.env_id, model=task.model)
    return [flatten(rec, task.group, task.member, task.subset, i) for i, rec in enumerate(recs)]


@dataclass
class BenchmarkResult:
    """Every episode (`records`: flatten's rows), the per-group `summary` (aggregate) and the
    `paired` verdicts against the Petri net on the held-out objects (paired.compare)."""

    records: list[dict]
    summary: list[dict]
    paired: list[dict]
    wall_s: float


def compare_policies(policies: list, n_heldout: int, env_id: str = LATEST, *,
                     heldout_seed: int = BENCH_SEED, workers: int = 1,
                     model: dict | None = None, scripted=SCRIPTED, batched: bool = True,
                     progress=None) -> BenchmarkResult:
    """Every policy (a SPEC of `specs.resolve`, or a Python policy object, class or factory)
    and the scripted baselines on the six Table II scenarios and on `n_heldout` held-out random
    objects (env seeds from `heldout_seed`), each paired with the Petri net on the same objects.
    Saved models run the held-out objects in batches (`batched`) unless `batched` is False.
    `model`: how saved models load (action_mode, vecnormalize). `progress(task)` is called as
    each policy finishes a set, with its group, member, set, episodes and the totals so far.
    Strings go to `workers` processes; Python objects run in this one."""
    from fluidgrip_env.baselines.batched import batchable
    from fluidgrip_env.params import check_integer

    n_heldout = check_integer("--heldout", n_heldout, 1, 100_000)
    heldout_seed = check_integer("--heldout-seed", heldout_seed, 0, 2**62)
    workers = check_integer("--workers", workers, 1, 4096)
    specs = resolve_policies(policies, env_id, (model or {}).get("action_mode"))
    objects = heldout_objects(n_heldout, heldout_seed)
    entries = [(name, name, name) for name in scripted] + [
        (p if isinstance(p, str) else s, s.group, s.member) for p, s in zip(policies, specs,
                                                                           strict=True)]
    tasks = []
    for (policy, group, member), spec in zip(entries, [None] * len(scripted) + specs,
                                             strict=True):
        heldout = ((n_heldout, heldout_seed) if batched and spec is not None and batchable(spec)
                   else objects)
        for subset, what in (("paper", [1, 2, 3, 4, 5, 6]), ("heldout", heldout)):
            tasks.append(EvalTask(policy, group, member, subset, what, env_id, model))
    total = sum(6 if t.subset == "paper" else n_heldout for t in tasks)
    t0 = time.perf_counter()
    parts: list = [None] * len(tasks)
    done = 0

    def finished(i: int, part: list) -> None:
        nonlocal done
        parts[i] = part
        done += len(part)
        if progress is not None:
            t = tasks[i]
            progress({"group": t.group, "member": t.member, "set": t.subset,
                      "episodes": len(part),
                      "success": float(np.mean([r["success"] for r in part])) if part else 0.0,
                      "done": done, "total": total, "wall_s": time.perf_counter() - t0})

    remote = [i for i, t in enumerate(tasks) if isinstance(t.policy, str)]
    local = [i for i, t in enumerate(tasks) if not isinstance(t.policy, str)]
    if min(workers, len(remote)) > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(min(workers, len(remote))) as pool:
            for i, part in zip(remote, pool.imap(_task, [tasks[i] for i in remote]),
                               strict=True):
                finished(i, part)
    else:
        for i in remote:
            finished(i, _task(tasks[i]))
    for i in local:
        finished(i, _task(tasks[i]))
    rows = [r for part in parts for r in part]  # task order: identical for any worker count
    wall = time.perf_counter() - t0
    paired = compare(rows) if "petri-net" in scripted else []
    return BenchmarkResult(rows, aggregate(rows), paired, wall)


def run_benchmark(policies: list, n_heldout: int, out: str, scripted=SCRIPTED,
                  workers: int = 1, overwrite: bool = False, env_id: str = LATEST,
                  heldout_seed: int = BENCH_SEED, model: dict | None = None,
                  batched: bool = True, progress=None) -> list[dict]:
    """`compare_policies` written into `out` (records.csv, summary.csv and .md, paired.csv,
    benchmark.json, the figures); returns the summary. Everything is checked before anything
    is run or written."""
    specs = resolve_policies(policies, env_id, (model or {}).get("action_mode"))
    check_out(out, overwrite)
    os.makedirs(out, exist_ok=True)
    res = compare_policies(policies, n_heldout, env_id, heldout_seed=heldout_seed,
                           workers=workers, model=model, scripted=scripted, batched=batched,
                           progress=progress)
    rows, summary, paired, wall = res.records, res.summary, res.paired, res.wall_s
    atomic_write(os.path.join(out, "records.csv"), _csv(rows))
    atomic_write(os.path.join(out, "summary.csv"), _csv(summary))
    if paired:
        atomic_write(os.path.join(out, "paired.csv"), _csv(paired))
    atomic_write(os.path.join(out, "summary.md"), format_summary(summary) + (
        "\n\nOn the held-out objects, each policy against the Petri net on the same objects:\n\n"
        + format_paired(paired) if paired else "") + (
        f"\n\nEvaluation wall time {wall:.0f} s for {len(rows)} episodes on {env_id}; held-out "
        f"objects: {n_heldout} (env seeds from {heldout_seed}).\n"))
    write_plots(summary, specs, out, rows)
    atomic_write(os.path.join(out, "benchmark.json"), json.dumps(
        {"policies": [s.text for s in specs], "env_id": env_id, "heldout": n_heldout,
         "heldout_seed": heldout_seed, "eval_wall_s": wall, "batched": batched,
         # each trained member's budget: what its train.json says ran, else what was asked
         "timesteps": {f"{s.group} {s.member}": s.record.get("timesteps_run",
                                                             s.record.get("timesteps"))
                       for s in specs if s.kind == "model" and "timesteps" in s.record},
         "summary": summary, "paired": paired},
        indent=2))
    return summary


def _csv(rows: list[dict]) -> str:
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def format_summary(summary: list[dict]) -> str:
    head = ("| set | policy | n | success | failed | phase 2 | Q_e | n_uV | n_uP | movement cm "
            "| return |\n|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in summary:
        cells = []
        for m in METRICS:
            ci = r[m + "_ci"]
            fmt = ".2f" if m in ("success", "failed", "phase2", "movement_cm") else ".1f"
            cells.append(f"{r[m]:{fmt}}" + ("" if math.isnan(ci) else f" ± {ci:{fmt}}"))
        lines.append(f"| {r['set']} | {r['group']} | {r['members']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_plots(summary, specs, out, rows) -> list[str]:
    """bars.png: each metric's mean on the held-out objects with its 95 % interval (Wilson's
    for the fractions of episodes, so never past 0 or 1); a panel that would be empty (no
    policy failed) is left out. Then the learning curves. Returns the metrics drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    held = [r for r in summary if r["set"] == "heldout"]
    shown = [m for m in METRICS if not (m == "failed" and all(r[m] == 0 for r in held))]
    fig = Figure(figsize=(12, 6), dpi=80)
    axes = fig.subplots(2, 5).ravel()
    for ax, m in zip(axes, shown, strict=False):
        names = [r["group"] for r in held]
        vals = [r[m] for r in held]
        if m in PROPORTIONS:
            err = np.zeros((2, len(held)))
            for i, r in enumerate(held):
                sel = [x[m] for x in rows if x["set"] == "heldout" and x["group"] == r["group"]
                       and math.isfinite(x[m])]
                lo, hi = wilson(sum(sel), len(sel))
                err[:, i] = (max(r[m] - lo, 0.0), max(hi - r[m], 0.0)) if sel else (0, 0)
        else:
            err = [0 if math.isnan(r[m + "_ci"]) else r[m + "_ci"] for r in held]
        ax.bar(range(len(held)), vals, yerr=err, color=[f"C{i}" for i in range(len(held))])
        ax.set_xticks(range(len(held)), names, rotation=30, fontsize=7)
        ax.set_title(TITLES[m], fontsize=9)
        if m in PROPORTIONS:
            ax.set_ylim(0, 1)
    for ax in axes[len(shown):]:
        ax.set_visible(False)
    fig.suptitle("held-out objects: mean and 95 % interval (Wilson's for fractions)",
                 fontsize=10)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    save_figure(fig, os.path.join(out, "bars.png"))
    write_learning_curves(held, specs, out)
    return shown


def write_learning_curves(held, specs, out):
    """Return and success of every trained run's evaluations (EvalCallback, held-out random
    objects, `eval/` beside its model) against env-steps and wall-clock, with the scripted
    baselines' benchmark levels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7), dpi=100)
    axes = fig.subplots(2, 2, sharey="row")
    runs = [s for s in specs if s.kind == "model"]
    colour = {g: f"C{i + 2}" for i, g in enumerate(sorted({s.group for s in runs}))}
    seen = set()
    for spec in runs:
        d = os.path.dirname(os.path.abspath(spec.target))
        p = os.path.join(d, "eval", "evaluations.npz")
        if not os.path.isfile(p):
            continue
        ev = np.load(p)
        g = spec.group
        label = g if g not in seen else None
        seen.add(g)
        steps = ev["timesteps"]
        wall_p = os.path.join(d, "eval", "wall_s.npy")
        wall = np.load(wall_p) if os.path.isfile(wall_p) else None
        rows = [("return", ev["results"].mean(axis=1))]
        if "successes" in ev.files and ev["successes"].size:
            rows.append(("success", ev["successes"].mean(axis=1)))
        for r, (_, y) in enumerate(rows):
            axes[r, 0].plot(steps, y, color=colour[g], alpha=0.8, label=label)
            if wall is not None and len(wall) == len(steps):
                axes[r, 1].plot(wall, y, color=colour[g], alpha=0.8)
    for name, key, ls in (("petri-net", "petri-net", "-"), ("plan", "no-coordination", "--")):
        ref = next((r for r in held if r["group"] == key), None)
        if ref is None:
            continue
        for r, m in enumerate(("return", "success")):
            for c in (0, 1):
                axes[r, c].axhline(ref[m], color="k", ls=ls, lw=1,
                                   label=f"{name} (benchmark)" if (r, c) == (0, 0) else None)
    axes[0, 0].set_ylabel("return (mean of the evaluation's episodes)")
    axes[1, 0].set_ylabel("success rate")
    axes[1, 0].set_xlabel("env-steps")
    axes[1, 1].set_xlabel("wall-clock s since the run began")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("learning curves: evaluations on held-out random objects during training",
                 fontsize=10)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    save_figure(fig, os.path.join(out, "learning_curves.png"))
