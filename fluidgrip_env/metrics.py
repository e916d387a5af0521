"""The paper's criteria against the paper: Tables III/IV and the claims built on them.

Where each part is computed:
- per sample (compiled, inside the step): the terms of Q_e (eqs. 18-20: the relative angle
  deviation and K_R times the torque deviation, squared), the open valves (eq. 21) and the pump's
  change of direction (eq. 22), in `simulation.sample.measure_step`;
- per episode: their sums, the push impulse, the hold, the release and a good grasp
  (`is_success`, docs/model.md section 4), in the task (`task.py`: `record` and `judge`, compiled
  into the step; `GraspTask.criteria` and `batch_criteria` read them);
- against the paper (here): the Table III/IV entries within tolerance (`paper_comparison`,
  `paper_agreement`) and the paper's qualitative claims (`claims`), which the CLI prints and
  the tests assert.
"""

from __future__ import annotations

from typing import NamedTuple

from fluidgrip_env.scenarios import paper_tables

# ------------------------------------------------------------------ Tables III/IV

# an entry of Tables III/IV agrees with the paper within these: counts and Q_e within a factor
# of FACTOR, movements within MOVE_CM, the phases equal
FACTOR = 2.0
MOVE_CM = 0.25
# (our record's key, the paper's key, "ratio" or "difference" or "equal")
PAPER_ENTRIES = (("n_up", "n_up", "ratio"), ("n_uv", "n_uv", "ratio"),
                 ("dx_cm", "dx", "difference"), ("dy_cm", "dy", "difference"),
                 ("q_e", "Q_e", "ratio"), ("phases", "phases", "equal"))
LC, NC = "petri-net", "no-coordination"  # the paper's runs with and without coordination


def paper_row(policy: str, scenario) -> dict | None:
    t = paper_tables()
    key = ("table_III_with_coordination" if policy == LC else
           "table_IV_without_coordination" if policy == NC else None)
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


class Yardsticks(NamedTuple):
    """Tables III/IV per kind, as the controller issue counts them: (within, of) per kind, the
    phases outside no-LC S5/S6 (a policy-independent monitor cannot give the paper's [1 3]
    there), Δy over the ten contact runs (S2 never touches), the six S2 figures (n_uV, n_uP,
    Q_e of both policies), the mean Δy offset against the paper's (cm) and each scenario's n_uV
    ratio with coordination to without it, ours and the paper's."""

    kinds: dict
    s2: tuple[int, int]
    dy_offset_cm: float
    n_uv_ratios: dict


def yardsticks(records) -> Yardsticks | None:
    """The per-kind counts over both baselines' records of the six Table II scenarios (None
    if any of those twelve runs is missing)."""
    by = {(r["policy"], r["scenario"]): r for r in records}
    if not all((pol, s) in by for pol in (LC, NC) for s in range(1, 7)):
        return None
    kinds = {k: [0, 0] for k in ("phases", "Q_e", "n_uV", "n_uP", "dx", "dy")}
    s2 = [0, 0]
    dy = []
    for pol in (LC, NC):
        for s in range(1, 7):
            c = paper_comparison(by[(pol, s)])
            for kind, key in (("Q_e", "Q_e"), ("n_uV", "n_uv"), ("n_uP", "n_up"), ("dx", "dx")):
                kinds[kind][0] += c[key]["within"]
                kinds[kind][1] += 1
                if s == 2 and kind != "dx":
                    s2[0] += c[key]["within"]
                    s2[1] += 1
            if not (pol == NC and s in (5, 6)):
                kinds["phases"][0] += c["phases"]["within"]
                kinds["phases"][1] += 1
            if s != 2:
                kinds["dy"][0] += c["dy"]["within"]
                kinds["dy"][1] += 1
                dy.append(c["dy"]["difference"])
    t = paper_tables()
    ratios = {s: (by[(LC, s)]["n_uv"] / by[(NC, s)]["n_uv"],
                  t["table_III_with_coordination"][str(s)]["n_uv"]
                  / t["table_IV_without_coordination"][str(s)]["n_uv"]) for s in range(1, 7)}
    return Yardsticks({k: tuple(v) for k, v in kinds.items()}, tuple(s2),
                      sum(dy) / len(dy), ratios)


# ------------------------------------------------------------------ the paper's claims


class Claim(NamedTuple):
    text: str
    hard: bool      # must hold (tests, check-paper-claims); else reported only
    holds: bool
    detail: str
    phases: bool = False  # a claim on the phases reached (the controller issue counts them apart)


def hard_claims_hold(records, phases_only: bool = False) -> bool:
    """Whether every hard claim judged on `records` holds (only those on the phases, if
    asked)."""
    return all(c.holds for c in claims(records) if c.hard and (c.phases or not phases_only))


def _complete(r) -> bool:
    return {1, 3, 5} <= set(r["phases"])


def claims(records) -> list[Claim]:
    """The paper's claims (tables.json) judged on records of the two baselines on Table II;
    a claim is judged only where its runs are among the records. Two are not hard: the
    uncoordinated 5 and 6 staying incomplete (a policy-independent monitor cannot see it,
    docs/model.md section 4) and the push-impulse proxy."""
    by = {(r["policy"], r["scenario"]): r for r in records}

    def have(*keys):
        return all(k in by for k in keys)

    out = []
    if have(*[(LC, s) for s in (1, 3, 4, 5, 6)]):
        ok = all(_complete(by[(LC, s)]) for s in (1, 3, 4, 5, 6)) and all(
            2 in by[(LC, s)]["phases"] for s in (5, 6))
        out.append(Claim("With LC, scenarios 1, 3-6 reach phases 1, 3, 5; 5 and 6 pass through "
                         "phase 2", True, ok,
                         ", ".join(f"S{s} {by[(LC, s)]['phases']}" for s in (1, 3, 4, 5, 6)),
                         phases=True))
    if have(*[(NC, s) for s in (1, 3, 4)]):
        out.append(Claim("Without LC, scenarios 1, 3, 4 reach phases 1, 3, 5", True,
                         all(_complete(by[(NC, s)]) for s in (1, 3, 4)),
                         ", ".join(f"S{s} {by[(NC, s)]['phases']}" for s in (1, 3, 4)),
                         phases=True))
    if have((NC, 5), (NC, 6)):
        inc = all(not _complete(by[(NC, s)]) for s in (5, 6))
        detail = ", ".join(f"S{s} {by[(NC, s)]['phases']}" for s in (5, 6))
        if not inc:
            detail += (" -- with one policy-independent monitor the early finger pushes the "
                       "object into the other one and the plan's common release reaches "
                       "phase 5 (docs/model.md)")
        out.append(Claim("Without LC, scenarios 5 and 6 stay incomplete", False, inc, detail,
                         phases=True))
    if have((LC, 2), (NC, 2)):
        ok = all(sorted(set(by[(p, 2)]["phases"])) == [1] and by[(p, 2)]["phase3_not_reached"]
                 for p in (LC, NC))
        out.append(Claim("Scenario 2 reaches phase 1 only, reported as 'phase 3 not reached'",
                         True, ok, f"LC {by[(LC, 2)]['phases']}, no LC {by[(NC, 2)]['phases']}",
                         phases=True))
    pairs = [s for s in range(1, 7) if have((LC, s), (NC, s))]
    if pairs:
        q = all(by[(LC, s)]["q_e"] < by[(NC, s)]["q_e"] for s in pairs)
        v = all(by[(LC, s)]["n_uv"] <= by[(NC, s)]["n_uv"] for s in pairs)
        out.append(Claim("LC lowers Q_e in every scenario and never raises n_uV", True, q and v,
                         "; ".join(f"S{s} Q_e {by[(LC, s)]['q_e']:.2f}/{by[(NC, s)]['q_e']:.2f} "
                                   f"n_uV {by[(LC, s)]['n_uv']}/{by[(NC, s)]['n_uv']}"
                                   for s in pairs)))
    pushes = [s for s in (5, 6) if have((LC, s), (NC, s))]
    if pushes:
        ok = all(by[(LC, s)]["push_impulse_ns"] < 0.5 * by[(NC, s)]["push_impulse_ns"]
                 for s in pushes)
        out.append(Claim(
            "Push impulse before all fingers touch: LC < half of no LC (5, 6)", False, ok,
            "; ".join(f"S{s} {by[(LC, s)]['push_impulse_ns'] * 1e3:.1f}/"
                      f"{by[(NC, s)]['push_impulse_ns'] * 1e3:.1f} mN s, of which "
                      f"{by[(LC, s)]['push_undetected_ns'] * 1e3:.1f}/"
                      f"{by[(NC, s)]['push_undetected_ns'] * 1e3:.1f} before the first "
                      "contact was detected (no policy can act on it)" for s in pushes)))
    return out
