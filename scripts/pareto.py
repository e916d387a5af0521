"""Success against Q_e for every policy of a benchmark: the Pareto front (issue 34).

    python scripts/pareto.py [--benchmark benchmarks/learned/v5] [--out DIR]

Reads <benchmark>/records.csv (`fluidgrip benchmark`: every policy and training seed on the same
held-out objects) and, where they are there, <benchmark>/checkpoints.json and
<benchmark>/*/checkpoints.json (`eval_checkpoints.py`: every checkpoint on the benchmark's first
objects). Draws each policy, seed and checkpoint at its held-out success and mean Q_e, and
joins the points that no other beats in both (more success, less Q_e); a checkpoint has its
policy's colour. pareto.png and pareto.json go to --out (default: a new temporary folder).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from fluidgrip_env.baselines.results_store import atomic_write, out_or_temporary, save_figure


def points(folder: Path) -> list[dict]:
    """One point per (policy, member) on the held-out objects, then per checkpoint."""
    with open(folder / "records.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r["set"] == "heldout"]
    out = []
    for key in dict.fromkeys((r["group"], r["member"]) for r in rows):
        sel = [r for r in rows if (r["group"], r["member"]) == key]
        q = np.array([float(r["q_e"]) for r in sel])
        out.append({"policy": key[0], "member": key[1], "kind": "final",
                    "success": float(np.mean([float(r["success"]) for r in sel])),
                    "q_e": float(np.nanmean(q)), "objects": len(sel)})
    # the checkpoints beside the benchmark, and those of its subfolders (one kind of run each)
    for ck in [folder / "checkpoints.json", *sorted(folder.glob("*/checkpoints.json"))]:
        if not ck.is_file():
            continue
        d = json.loads(ck.read_text())
        out += [{"policy": r["run"], "member": f"{r['steps']} steps", "kind": "checkpoint",
                 "success": r["success"], "q_e": r["q_e"], "objects": d["heldout"]}
                for r in d["rows"]]
    return out


def front(pts: list[dict]) -> list[dict]:
    """The points that no other has both more success and less Q_e than (ties kept)."""
    return sorted((p for p in pts if not any(
        o["success"] >= p["success"] and o["q_e"] <= p["q_e"]
        and (o["success"] > p["success"] or o["q_e"] < p["q_e"]) for o in pts)),
        key=lambda p: p["q_e"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--benchmark", default="benchmarks/learned/v5")
    ap.add_argument("--out", help="folder of the results (default: a new temporary one)")
    args = ap.parse_args(argv)
    folder = Path(args.benchmark)
    if not (folder / "records.csv").is_file():
        print(f"error: --benchmark {folder}: no records.csv (not a `fluidgrip benchmark` "
              "folder)", file=sys.stderr)
        return 2
    out = Path(out_or_temporary(args.out, "pareto"))
    out.mkdir(parents=True, exist_ok=True)
    pts = points(folder)
    best = front(pts)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # one colour a policy: a checkpoint (policy "<group>_s<seed>") takes its group's
    groups = list(dict.fromkeys(p["policy"] for p in pts if p["kind"] == "final"))
    colour = {g: f"C{i}" for i, g in enumerate(groups)}
    for kind, marker in (("checkpoint", "."), ("final", "o")):
        for pol in dict.fromkeys(p["policy"] for p in pts if p["kind"] == kind):
            sel = [p for p in pts if p["kind"] == kind and p["policy"] == pol]
            group = pol if kind == "final" else pol.rsplit("_s", 1)[0]
            ax.plot([p["q_e"] for p in sel], [p["success"] for p in sel], marker,
                    color=colour.get(group, "grey"), label=pol if kind == "final" else None,
                    alpha=0.5 if kind != "final" else 1)
    ax.plot([p["q_e"] for p in best], [p["success"] for p in best], "k--", lw=1,
            label="Pareto front")
    ax.set_xlabel("mean Q_e on the held-out objects (lower is better)")
    ax.set_ylabel("success on the held-out objects")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, str(out / "pareto.png"))
    cmd = "python scripts/pareto.py " + " ".join(sys.argv[1:] if argv is None else argv)
    atomic_write(str(out / "pareto.json"), json.dumps(
        {"command": cmd.strip(), "points": pts, "front": best}, indent=1) + "\n")
    for p in best:
        print(f"front: {p['policy']} {p['member']}: success {p['success']:.3f}, "
              f"Q_e {p['q_e']:.2f}")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
