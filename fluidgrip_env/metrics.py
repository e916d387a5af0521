"""The paper's criteria: eqs. 18-22, a good grasp, Tables III/IV and the claims built on them.

Where each part is computed:
- per sample (compiled, inside the step): the terms of Q_e (eqs. 18-20: the relative angle
  deviation and K_R times the torque deviation, squared), the open valves (eq. 21) and the pump's
  change of direction (eq. 22), in `closed_loop.measure_step`; their sums, the push impulse, the
  hold and the release, in `envs/episode.finish`, into the episode array `ep`;
- per episode (here): the criteria read from `ep` and the monitor, for one env
  (`episode_criteria`, which `FluidGripEnv` puts in every step's info) and for a batch of
  rows (`batch_criteria`, `FluidGripVectorEnv`), with one definition of a good grasp
  (`is_success`, docs/model.md section 4);
- against the paper: the Table III/IV entries within tolerance (`paper_comparison`,
  `paper_agreement`) and the paper's qualitative claims (`claims`), which the CLI prints and
  the tests assert.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fluidgrip_env.coordination.petri import GRASP
from fluidgrip_env.envs import episode as E
from fluidgrip_env.scenarios import CM, paper_tables

# ------------------------------------------------------------------ the episode's criteria


def episode_criteria(ep, reached, obj0, touch_part, hold_samples: int,
                     move_bound: float) -> dict:
    """The criteria of one episode so far. `ep`: the episode array, `reached`: the monitor's
    reached mask (index = phase), `obj0`: the object's start (x, y), m; `touch_part`: the
    indices in `ep` of the participating fingers' true contacts; `hold_samples`: the planned
    hold; `move_bound`: the largest movement of a good grasp, m."""
    v = ep.tolist()  # one conversion: every value below is a Python float
    m = reached.tolist()
    complete = m[1] and m[3] and m[5]
    dx = v[E.E_OBJ_X] - obj0[0]
    dy = v[E.E_OBJ_Y] - obj0[1]
    moved = math.sqrt(dx * dx + dy * dy)  # as batch_criteria computes it, bit for bit
    released = v[E.E_RELEASED] > 0.5 and not any(v[i] > 0.5 for i in touch_part)
    held = int(v[E.E_HELD])
    push = v[E.E_PUSH]
    return {
        "phases": [p for p in range(1, 6) if m[p]],
        "is_success": complete and held >= hold_samples and released and moved <= move_bound,
        "phases_complete": complete,
        "held_samples": held,
        "released": released,
        "moved_cm": moved / CM,
        "phase3_not_reached": not m[GRASP],
        "n_up": v[E.E_NUP],
        "n_uv": int(round(v[E.E_NUV])),
        "dx_cm": abs(dx) / CM,
        "dy_cm": abs(dy) / CM,
        "q_e": v[E.E_QE],
        "q_e_angle": v[E.E_QE_PHI],
        "q_e_torque": v[E.E_QE_M],
        "push_impulse_ns": push,
        "push_undetected_ns": v[E.E_PUSH_UNDET] if v[E.E_DETECTED] else push,
        "return": v[E.E_RETURN],
    }


def batch_criteria(ep, reached, obj0, touch_part, hold_samples: int,
                   move_bound: float) -> dict:
    """`episode_criteria` for rows: `ep` (B, size), `reached` (B, 6), `obj0` (B, 2); returns
    name -> (array over the rows, its dtype), the same values as episode_criteria row by row
    (tested through the vector env)."""
    complete = reached[:, 1] & reached[:, 3] & reached[:, 5]
    dx = ep[:, E.E_OBJ_X] - obj0[:, 0]
    dy = ep[:, E.E_OBJ_Y] - obj0[:, 1]
    moved = np.sqrt(dx * dx + dy * dy)
    touching = (ep[:, touch_part] > 0.5).any(axis=1)
    released = (ep[:, E.E_RELEASED] > 0.5) & ~touching
    held = ep[:, E.E_HELD].astype(np.int64)
    success = complete & (held >= hold_samples) & released & (moved <= move_bound)
    phases = np.empty(len(ep), object)
    phases[:] = [np.flatnonzero(m).tolist() for m in reached]
    undetected = np.where(ep[:, E.E_DETECTED] > 0.5, ep[:, E.E_PUSH_UNDET], ep[:, E.E_PUSH])
    return {
        "phases": (phases, object), "is_success": (success, bool),
        "phases_complete": (complete, bool), "held_samples": (held, np.int64),
        "released": (released, bool), "moved_cm": (moved / CM, np.float64),
        "phase3_not_reached": (~reached[:, GRASP], bool),
        "n_up": (ep[:, E.E_NUP], np.float64),
        "n_uv": (np.round(ep[:, E.E_NUV]).astype(np.int64), np.int64),
        "dx_cm": (np.abs(dx) / CM, np.float64), "dy_cm": (np.abs(dy) / CM, np.float64),
        "q_e": (ep[:, E.E_QE], np.float64), "q_e_angle": (ep[:, E.E_QE_PHI], np.float64),
        "q_e_torque": (ep[:, E.E_QE_M], np.float64),
        "push_impulse_ns": (ep[:, E.E_PUSH], np.float64),
        "push_undetected_ns": (undetected, np.float64),
        "return": (ep[:, E.E_RETURN], np.float64),
    }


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


# ------------------------------------------------------------------ the paper's claims


class Claim(NamedTuple):
    text: str
    hard: bool      # must hold (tests, check-paper-claims); else reported only
    holds: bool
    detail: str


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
                         ", ".join(f"S{s} {by[(LC, s)]['phases']}" for s in (1, 3, 4, 5, 6))))
    if have(*[(NC, s) for s in (1, 3, 4)]):
        out.append(Claim("Without LC, scenarios 1, 3, 4 reach phases 1, 3, 5", True,
                         all(_complete(by[(NC, s)]) for s in (1, 3, 4)),
                         ", ".join(f"S{s} {by[(NC, s)]['phases']}" for s in (1, 3, 4))))
    if have((NC, 5), (NC, 6)):
        inc = all(not _complete(by[(NC, s)]) for s in (5, 6))
        detail = ", ".join(f"S{s} {by[(NC, s)]['phases']}" for s in (5, 6))
        if not inc:
            detail += (" -- with one policy-independent monitor the early finger pushes the "
                       "object into the other one and the plan's common release reaches "
                       "phase 5 (docs/model.md)")
        out.append(Claim("Without LC, scenarios 5 and 6 stay incomplete", False, inc, detail))
    if have((LC, 2), (NC, 2)):
        ok = all(sorted(set(by[(p, 2)]["phases"])) == [1] and by[(p, 2)]["phase3_not_reached"]
                 for p in (LC, NC))
        out.append(Claim("Scenario 2 reaches phase 1 only, reported as 'phase 3 not reached'",
                         True, ok, f"LC {by[(LC, 2)]['phases']}, no LC {by[(NC, 2)]['phases']}"))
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
