"""Paired verdicts of the benchmark: every policy against a reference on the same objects.

The unit of evidence is the object. Per member (a training seed): success by exact McNemar
(the two-sided binomial test on the objects that only one of the two grasps); Q_e, movement and
n_uV by the mean of the per-object difference (policy minus reference) with its paired 95 % CI
(Student t), over the objects where neither episode failed. Pooled over a group's members: each
object's mean over the members against the reference's on it, success by the exact sign-flip
permutation test of those differences' mean, the rest by their paired CI over the objects; k
copies of one model so give the member's own verdict, not k times its evidence. "beats" /
"loses to" only at p < 0.01 (success).
"""

from __future__ import annotations

import math

import numpy as np

DIFFERENCES = ("q_e", "movement_cm", "n_uv")
ALPHA = 0.01  # the level at which a verdict says "beats"


def mcnemar(own: list[float], ref: list[float]) -> dict:
    """Objects only `own` grasps, only `ref` grasps, and the exact two-sided p."""
    only = int(sum(a > 0.5 and b < 0.5 for a, b in zip(own, ref, strict=True)))
    only_ref = int(sum(b > 0.5 and a < 0.5 for a, b in zip(own, ref, strict=True)))
    return {"only": only, "only_reference": only_ref, "p": _binomial_p(only, only_ref)}


def sign_flip_test(own: list[float], ref: list[float], members: int) -> dict:
    """The exact two-sided sign-flip permutation test of the mean per-object difference
    own - ref, where own is each object's fraction of `members` that grasp it: objects where
    own is above and below ref, and p. Each difference is a multiple of 1 / members, so the
    null distribution of their sum (every difference's sign flipped with probability 1/2) is
    exact on integers. On 0/1 successes it is McNemar's test. (The sign test on the same
    differences is biased here: an object that five seeds of a policy as good as the reference
    grasp with probability q < 1 is more often below the reference's 1 than above its 0.)"""
    d = np.asarray(own, float) - np.asarray(ref, float)
    z = np.rint(d * members).astype(np.int64)
    if np.any(np.abs(z - d * members) > 1e-9 * members):
        raise ValueError(f"each object's success must be a fraction of {members} members")
    total = int(np.abs(z).sum())
    pmf = np.zeros(2 * total + 1)
    pmf[total] = 1.0  # the sum's distribution over -total..total
    for step in np.abs(z[z != 0]).tolist():
        pmf = 0.5 * (np.roll(pmf, step) + np.roll(pmf, -step))  # support stays within bounds
    observed = abs(int(z.sum()))
    values = np.abs(np.arange(-total, total + 1))
    p = float(min(1.0, pmf[values >= observed].sum())) if observed else 1.0
    return {"only": int(np.sum(d > 0)), "only_reference": int(np.sum(d < 0)), "p": p,
            "sum": int(z.sum())}


def _binomial_p(k_own: int, k_ref: int) -> float:
    from scipy.stats import binomtest

    n = k_own + k_ref
    return float(binomtest(min(k_own, k_ref), n, 0.5).pvalue) if n else 1.0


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
    """The direction is the tested statistic's: the sum of the differences (in 1 / members)
    for the sign-flip test, the discordant counts' difference for McNemar (the same sum)."""
    if test["p"] < ALPHA:
        ahead = test.get("sum", test["only"] - test["only_reference"])
        return "beats" if ahead > 0 else "loses to"
    return "no significant difference from"


def compare(rows: list[dict], reference: str = "petri-net", subset: str = "heldout") -> list[dict]:
    """One row per (group, member or "pooled") against `reference`'s episodes on the objects
    of `subset`; rows carry "object", the object's index in the set. A pooled row counts
    objects: each object's mean over the group's members (who must all have run the same
    objects) against the reference's episode on it."""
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
            if member == "pooled":
                eps, test_name = _object_means(group, eps, members), \
                    f"sign-flip over objects (mean of {len(members)} members)"
            else:
                test_name = "McNemar"
            pair = [ref[r["object"]] for r in eps]
            own, theirs = [r["success"] for r in eps], [r["success"] for r in pair]
            test = (sign_flip_test(own, theirs, len(members)) if member == "pooled"
                    else mcnemar(own, theirs))
            row = {"group": group, "member": member, "reference": reference,
                   "objects": len(eps), "success": float(np.mean(own)),
                   "reference_success": float(np.mean(theirs)),
                   **{k: test[k] for k in ("only", "only_reference", "p")},
                   "verdict": verdict(test), "test": test_name}
            for m in DIFFERENCES:
                mean, lo, hi, n = paired_ci([r[m] for r in eps], [r[m] for r in pair])
                row.update({f"d_{m}": mean, f"d_{m}_lo": lo, f"d_{m}_hi": hi})
            out.append(row)
    return out


def _object_means(group: str, eps: list[dict], members: list[str]) -> list[dict]:
    """One row per object: the mean over the members of success and of each difference's
    figure (over the members whose episode did not fail, NaN where all failed)."""
    by_object: dict = {}
    for r in eps:
        by_object.setdefault(r["object"], []).append(r)
    out = []
    for obj in sorted(by_object):
        rs = by_object[obj]
        if sorted(r["member"] for r in rs) != members:
            raise ValueError(f"{group}: object {obj} was not run once by each of its "
                             f"{len(members)} members; the pooled test pairs objects")
        row = {"object": obj, "success": float(np.mean([r["success"] for r in rs]))}
        for m in DIFFERENCES:
            v = np.asarray([r[m] for r in rs], float)
            v = v[np.isfinite(v)]
            row[m] = float(v.mean()) if v.size else float("nan")
        out.append(row)
    return out


def format_paired(rows: list[dict]) -> str:
    head = ("| policy | member | objects | success (reference) | objects it / the reference "
            "grasps more often | p | verdict | ΔQ_e [95 % CI] | Δmovement cm | Δn_uV |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        diffs = [f"{r[f'd_{m}']:+.2f} [{r[f'd_{m}_lo']:+.2f}, {r[f'd_{m}_hi']:+.2f}]"
                 for m in DIFFERENCES]
        lines.append(f"| {r['group']} | {r['member']} | {r['objects']} | {r['success']:.3f} "
                     f"({r['reference_success']:.3f}) | {r['only']} / {r['only_reference']} | "
                     f"{r['p']:.2g} | {r['verdict']} {r['reference']} | " + " | ".join(diffs)
                     + " |")
    if any(r["member"] == "pooled" for r in rows):
        lines += ["", "p: exact McNemar for a member; for a pooled row the exact sign-flip "
                  "permutation test over the objects, each object's mean over the members "
                  "against the reference's episode on it."]
    return "\n".join(lines)
