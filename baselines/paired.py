"""Paired verdicts of the benchmark: every policy against a reference on the same objects.

Success: exact McNemar (two-sided binomial test on the objects that only one of the two grasps).
Q_e, movement and n_uV: the mean of the per-object difference (policy minus reference) with its
paired 95 % CI (Student t), over the objects where neither episode failed. Per member (a
training seed) and pooled over the members: each member's episode on an object paired with the
reference's on the same object. "beats" / "loses to" only at p < 0.01 (success).
"""

from __future__ import annotations

import math

import numpy as np

DIFFERENCES = ("q_e", "movement_cm", "n_uv")
ALPHA = 0.01  # the level at which a verdict says "beats"


def mcnemar(own: list[float], ref: list[float]) -> dict:
    """Objects only `own` grasps, only `ref` grasps, and the exact two-sided p."""
    from scipy.stats import binomtest

    only = int(sum(a > 0.5 and b < 0.5 for a, b in zip(own, ref, strict=True)))
    only_ref = int(sum(b > 0.5 and a < 0.5 for a, b in zip(own, ref, strict=True)))
    n = only + only_ref
    return {"only": only, "only_reference": only_ref,
            "p": float(binomtest(min(only, only_ref), n, 0.5).pvalue) if n else 1.0}


def paired_ci(own: list[float], ref: list[float]) -> tuple[float, float, float, int]:
    """Mean difference own - ref and its 95 % CI over the pairs where both are finite."""
    from scipy.stats import t

    d = np.asarray(own, float) - np.asarray(ref, float)
    d = d[np.isfinite(d)]
    n = int(d.size)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    mean = float(d.mean())
    if n < 2:
        return mean, float("nan"), float("nan"), n
    half = float(t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def verdict(test: dict) -> str:
    if test["p"] < ALPHA:
        return "beats" if test["only"] > test["only_reference"] else "loses to"
    return "no significant difference from"


def compare(rows: list[dict], reference: str = "petri-net", subset: str = "heldout") -> list[dict]:
    """One row per (group, member or "pooled") against `reference`'s episodes on the objects
    of `subset`; rows carry "object", the object's index in the set."""
    sel = [r for r in rows if r["set"] == subset]
    ref = {r["object"]: r for r in sel if r["group"] == reference}
    if not ref:
        raise ValueError(f"the benchmark has no {reference!r} episodes on the {subset} objects")
    out = []
    for group in sorted({r["group"] for r in sel} - {reference}):
        mine = [r for r in sel if r["group"] == group]
        members = sorted({r["member"] for r in mine})
        for member in [*members, "pooled"] if len(members) > 1 else members:
            eps = [r for r in mine if member == "pooled" or r["member"] == member]
            if any(r["object"] not in ref for r in eps):
                raise ValueError(f"{group} {member}: an object that {reference} did not run")
            pair = [ref[r["object"]] for r in eps]
            test = mcnemar([r["success"] for r in eps], [r["success"] for r in pair])
            row = {"group": group, "member": member, "reference": reference,
                   "objects": len(eps), "success": float(np.mean([r["success"] for r in eps])),
                   "reference_success": float(np.mean([r["success"] for r in pair])), **test,
                   "verdict": verdict(test)}
            for m in DIFFERENCES:
                mean, lo, hi, n = paired_ci([r[m] for r in eps], [r[m] for r in pair])
                row.update({f"d_{m}": mean, f"d_{m}_lo": lo, f"d_{m}_hi": hi})
            out.append(row)
    return out


def format_paired(rows: list[dict]) -> str:
    head = ("| policy | member | objects | success (reference) | only it / only the reference "
            "| McNemar p | verdict | ΔQ_e [95 % CI] | Δmovement cm | Δn_uV |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        diffs = [f"{r[f'd_{m}']:+.2f} [{r[f'd_{m}_lo']:+.2f}, {r[f'd_{m}_hi']:+.2f}]"
                 for m in DIFFERENCES]
        lines.append(f"| {r['group']} | {r['member']} | {r['objects']} | {r['success']:.3f} "
                     f"({r['reference_success']:.3f}) | {r['only']} / {r['only_reference']} | "
                     f"{r['p']:.2g} | {r['verdict']} {r['reference']} | " + " | ".join(diffs)
                     + " |")
    return "\n".join(lines)
