"""The grasp task: the episode's record, the reward terms and their weights, a good grasp, the
criteria (eqs. 18-22 summed over the episode).

Everything the env's reward and success depend on besides the plant is here, once:
- the episode record `ep` (float64; the E_* scalars, then u_V[N], the true joint torques M[N]
  and the true finger contacts[n]) and the task table `w` (the W_* entries) that the compiled
  step reads;
- `record`, compiled: one sample's criteria, push impulse and reward terms into `ep`; then
  `judge`, compiled: the episode's criteria so far, a good grasp among them (`is_success`),
  into `ep`. The env's step calls both after every sample and `judge` at every start, so the
  criteria are always in `ep` and cost the step a few dozen operations;
- `GraspTask`: the weights (`reward_weights_of`, defaults `REWARD_DEFAULTS`), the planned hold
  and the table; `criteria` (one env) and `batch_criteria` (rows of a batch) read what `judge`
  wrote, the same values either way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fluidgrip_env.coordination.petri import GRASP, PRESHAPE, REMOVAL
from fluidgrip_env.jit import NO_RUNTIME
from fluidgrip_env.layout import Layout, at
from fluidgrip_env.params import check_range
from fluidgrip_env.plant.layout import O_X, O_Y
from fluidgrip_env.simulation.sample import (
    OUT_DIRCHG,
    OUT_M,
    OUT_NVALVE,
    OUT_QE_M,
    OUT_QE_PHI,
    OUT_TOUCH,
    OUT_UP,
)

CM = 0.01  # m: the movement term and the criteria's movements are in cm (the paper's unit)

TERMS = ("deviation", "valve", "pump", "movement", "grasp", "hold", "release")
# the episode record `ep`: its scalars, then the last valve commands and true joint torques
# (N each) and the true contact per finger (n). Of the scalars: release_reached, every
# participating finger in phase 5 after the grasp, whatever its quality; in3, samples with every
# participating finger in phase 3; held, those of them in which each participating finger's
# true torque sum is within the hold tolerance of its planned one; then the criteria `judge`
# writes: a good grasp, phases 1, 3, 5 reached, released (the release reached and no
# participating finger touching), the object's displacement (m) and distance moved (m), the
# reached phases as a bit mask (bit p: phase p); then the reward terms, in TERMS order. Last,
# for the step's info, which reads the whole record as one list: each finger's detected contact
# (1 or 0) and the monitor's phase of each participating finger (the first nf of n)
EPISODE = Layout("ep", (
    *((name, 1) for name in (
        "k", "ok", "up", "push", "detected", "push_undet", "all_touched", "grasped",
        "release_reached", "qe", "qe_phi", "qe_m", "nuv", "nup", "return", "obj_x", "obj_y",
        "reward", "in3", "held", "success", "complete", "released", "dx", "dy", "moved",
        "phases")),
    ("terms", len(TERMS)), ("uv", "N"), ("m", "N"), ("touch", "n"), ("contact", "n"),
    ("phase", "n")))
# the scalars' indices (their offsets hold no N or n), and the kernels' offsets of the rest
(E_K, E_OK, E_UP, E_PUSH, E_DETECTED, E_PUSH_UNDET, E_ALL_TOUCHED, E_GRASPED,
 E_RELEASE_REACHED, E_QE, E_QE_PHI, E_QE_M, E_NUV, E_NUP, E_RETURN, E_OBJ_X, E_OBJ_Y, E_REWARD,
 E_IN3, E_HELD, E_SUCCESS, E_COMPLETE, E_RELEASED, E_DX, E_DY, E_MOVED, E_PHASES, E_TERMS) = (
    EPISODE.coef(b)[2] for b, _ in EPISODE.blocks[:28])
EP_UV, EP_M, EP_TOUCH, EP_CONTACT, EP_PHASE = (
    EPISODE.coef(b) for b in ("uv", "m", "touch", "contact", "phase"))
NE_SCALARS = EP_UV[2]
# the task table `w`: the reward weights in TERMS order, then the hold tolerance (relative), the
# planned hold (samples: the hold reward is paid for at most these), the movement bound of a
# good grasp (m), the held samples a good grasp needs (the planned hold less its slack), and the
# planned grasp torque sum of each participating finger (N m)
W_HOLD_TOL = len(TERMS)
W_HOLD_N = W_HOLD_TOL + 1
W_MOVE = W_HOLD_TOL + 2
W_HOLD_NEED = W_HOLD_TOL + 3
W_MGRASP_F = W_HOLD_TOL + 4
# the int64 table `lay`: where the task reads x (object position, push impulse) and cs (the
# first finger contact flag, the first M_hat)
LAY_OX, LAY_OY, LAY_PUSH, LAY_CF, LAY_MHAT = range(5)
NLAY = 5

REWARD_DEFAULTS = {
    "deviation": 0.05, "valve": 0.01, "pump": 0.05, "movement": 10.0,
    "grasp": 5.0, "hold": 0.2, "release": 5.0,
}
# the reached phases of every bit mask E_PHASES can hold
PHASE_LISTS = tuple(tuple(p for p in range(PRESHAPE, REMOVAL + 1) if m >> p & 1)
                    for m in range(1 << (REMOVAL + 1)))


def episode_size(n_joints: int, n_fingers: int) -> int:
    return EPISODE.size(n_joints, n_fingers)


def reward_weights_of(reward_weights: dict | None) -> dict:
    """The defaults with `reward_weights` applied; every key known, every weight in
    [0, 1e6] (one-line errors otherwise)."""
    weights = dict(REWARD_DEFAULTS)
    if reward_weights is not None:
        unknown = set(reward_weights) - set(REWARD_DEFAULTS)
        if unknown:
            raise ValueError(f"unknown reward_weights key(s) {sorted(unknown)}; accepted: "
                             f"{sorted(REWARD_DEFAULTS)}")
        for k, v in reward_weights.items():
            weights[k] = check_range(f"reward_weights[{k!r}]", v, 0.0, 1e6)
    return weights


# ------------------------------------------------------------------ compiled: the step's part


@njit(cache=True, **NO_RUNTIME)
def record(s, t, ok, all3, all5, any_contact):
    """One sample's part of the episode record: the object's position, the true outputs
    (valves, torques, contacts), the push impulse of the approach, the sums of eqs. 18-22, the
    hold and the reward terms into s.ep, then `judge`. `ok`: the sample stayed within the
    bounds (a failed one, rolled back, adds and earns nothing); all3 / all5: every participating
    finger now in phase 3 / 5; any_contact: one of them detected in contact. Bundles: the step's
    StepState `s` and StepTables `t` (envs/episode.py)."""
    ep, out, cs, w, lay = s.ep, s.out, s.cs, t.w, t.lay
    ox, oy = s.x[lay[LAY_OX]], s.x[lay[LAY_OY]]
    ddx, ddy = ox - ep[E_OBJ_X], oy - ep[E_OBJ_Y]
    move_cm = math.sqrt(ddx * ddx + ddy * ddy) / CM
    ep[E_OBJ_X], ep[E_OBJ_Y] = ox, oy
    part_fingers, part_joints, mgrasp_p, first = t.part_fingers, t.part_joints, t.mgrasp_p, t.first
    N = s.phi_s.shape[0]
    n = s.flags.shape[1]
    nf = part_fingers.shape[0]
    e_uv, e_m, e_touch = at(EP_UV, N, 0), at(EP_M, N, 0), at(EP_TOUCH, N, 0)
    q_phi = q_m = nv = dch = 0.0
    if ok:
        ep[E_UP] = out[OUT_UP]
        for q in range(N):
            ep[e_uv + q] = s.uv_new[q]
            ep[e_m + q] = out[at(OUT_M, N, 0) + q]
        for f in range(n):
            ep[e_touch + f] = out[at(OUT_TOUCH, N, 0) + f]
        # push impulse of the approach: until every finger has touched at the same time
        if ep[E_ALL_TOUCHED] < 0.5:
            ip = lay[LAY_PUSH]
            ep[E_PUSH] += s.x[ip] - s.x_before[ip]
            all_t = True
            for j in range(nf):
                all_t = all_t and ep[e_touch + part_fingers[j]] > 0.5
            ep[E_ALL_TOUCHED] = 1.0 if all_t else 0.0
        # the part no policy can act on: up to the end of the sample in which a contact is
        # first detected (every policy sees the contact only from the next sample on)
        if ep[E_DETECTED] < 0.5 and any_contact:
            ep[E_DETECTED] = 1.0
            ep[E_PUSH_UNDET] = ep[E_PUSH]
        q_phi, q_m = out[OUT_QE_PHI], out[OUT_QE_M]
        nv, dch = out[OUT_NVALVE], out[OUT_DIRCHG]
    dev = q_phi + q_m
    ep[E_QE] += dev
    ep[E_QE_PHI] += q_phi
    ep[E_QE_M] += q_m
    ep[E_NUV] += nv
    ep[E_NUP] += dch
    grasp = hold = release = 0.0
    if ok and all3:
        if ep[E_GRASPED] < 0.5:
            grasp = w[4]
            ep[E_GRASPED] = 1.0
        if ep[E_IN3] < w[W_HOLD_N]:
            acc = 0.0
            npj = part_joints.shape[0]
            for j in range(npj):
                # closeness of M_hat to the grasp torque, exp(-((M_hat - M_grasp)/M_grasp)^2)
                r = (cs[lay[LAY_MHAT] + part_joints[j]] - mgrasp_p[j]) / mgrasp_p[j]
                acc += math.exp(-(r * r))
            hold = w[5] * acc / npj
        ep[E_IN3] += 1.0
        held = True
        for j in range(nf):
            f = part_fingers[j]
            mf = 0.0
            for q in range(first[f], first[f + 1]):
                mf += ep[e_m + q]
            held = held and abs(mf - w[W_MGRASP_F + j]) <= w[W_HOLD_TOL] * w[W_MGRASP_F + j]
        if held:
            ep[E_HELD] += 1.0
    released_now = ok and ep[E_GRASPED] > 0.5 and ep[E_RELEASE_REACHED] < 0.5 and all5
    if released_now:
        ep[E_RELEASE_REACHED] = 1.0
    judge(s, t)
    if released_now and ep[E_SUCCESS] > 0.5:
        release = w[6]  # the release bonus is for a good grasp only, judged now
    i = E_TERMS
    ep[i], ep[i + 1], ep[i + 2], ep[i + 3] = -w[0] * dev, -w[1] * nv, -w[2] * dch, -w[3] * move_cm
    ep[i + 4], ep[i + 5], ep[i + 6] = grasp, hold, release
    reward = 0.0
    for j in range(len(TERMS)):
        reward += ep[i + j]
    ep[E_REWARD] = reward
    ep[E_RETURN] += reward


@njit(cache=True, **NO_RUNTIME)
def judge(s, t):
    """The episode's criteria so far into s.ep (E_SUCCESS .. E_PHASES). A good grasp, all of:
    phases 1, 3 and 5 reached; the planned hold kept (t.w[W_HOLD_NEED] samples, the plan's less
    MetricParams.hold_slack); released: phase 5 reached after the grasp and no participating
    finger touching the object now; the object moved by at most t.w[W_MOVE] from where it
    started (s.O)."""
    ep, reached = s.ep, s.reached
    e_touch = at(EP_TOUCH, s.phi_s.shape[0], 0)
    mask = 0
    for p in range(reached.shape[0]):
        if reached[p]:
            mask += 1 << p
    ep[E_PHASES] = mask
    complete = reached[PRESHAPE] and reached[GRASP] and reached[REMOVAL]
    touching = False
    for j in range(t.part_fingers.shape[0]):
        touching = touching or ep[e_touch + t.part_fingers[j]] > 0.5
    released = ep[E_RELEASE_REACHED] > 0.5 and not touching
    dx = ep[E_OBJ_X] - s.O[O_X]
    dy = ep[E_OBJ_Y] - s.O[O_Y]
    moved = math.sqrt(dx * dx + dy * dy)
    good = complete and ep[E_HELD] >= t.w[W_HOLD_NEED] and released and moved <= t.w[W_MOVE]
    ep[E_COMPLETE] = 1.0 if complete else 0.0
    ep[E_RELEASED] = 1.0 if released else 0.0
    ep[E_SUCCESS] = 1.0 if good else 0.0
    ep[E_DX], ep[E_DY], ep[E_MOVED] = dx, dy, moved


# ------------------------------------------------------------------ Python: the task's tables


class GraspTask:
    """The task for a plan (its torques and M_grasp), the joints' fingers, the participating
    fingers, the metric parameters, the sample time (s) and the reward weights."""

    def __init__(self, weights: dict, metric_params, plan_torque, m_grasp, finger_of,
                 part_fingers, sample_time: float):
        self.weights = weights
        # the planned hold: samples at the full grasp torque, in every joint
        self.hold_samples = int(np.sum(np.all(plan_torque >= (1.0 - 1e-12) * m_grasp, axis=1)))
        # what a good grasp must hold of it: the criterion resolves one sample, so the slack is
        # whole samples (MetricParams.hold_slack), and a grasp holds one sample at least
        slack = round(metric_params.hold_slack / sample_time)
        self.hold_needed = max(min(self.hold_samples, 1), self.hold_samples - slack)
        mgrasp_f = [float(m_grasp[finger_of == f].sum()) for f in part_fingers]
        self.table = np.array([weights[t] for t in TERMS]
                              + [metric_params.hold_tolerance, self.hold_samples,
                                 metric_params.move_bound, self.hold_needed] + mgrasp_f)


# the criteria of one episode so far, each read from its record `v` (`ep.tolist()`, as `judge`
# left it): the names of Tables III/IV's columns and of a good grasp, in the infos' order
CRITERIA = {
    "phases": lambda v: list(PHASE_LISTS[int(v[E_PHASES])]),
    "is_success": lambda v: v[E_SUCCESS] > 0.5,
    "phases_complete": lambda v: v[E_COMPLETE] > 0.5,
    "held_samples": lambda v: int(v[E_HELD]),
    "released": lambda v: v[E_RELEASED] > 0.5,
    "moved_cm": lambda v: v[E_MOVED] / CM,
    "phase3_not_reached": lambda v: not int(v[E_PHASES]) >> GRASP & 1,
    "n_up": lambda v: v[E_NUP],
    "n_uv": lambda v: round(v[E_NUV]),
    "dx_cm": lambda v: abs(v[E_DX]) / CM,
    "dy_cm": lambda v: abs(v[E_DY]) / CM,
    "q_e": lambda v: v[E_QE],
    "q_e_angle": lambda v: v[E_QE_PHI],
    "q_e_torque": lambda v: v[E_QE_M],
    "push_impulse_ns": lambda v: v[E_PUSH],
    "push_undetected_ns": lambda v: v[E_PUSH_UNDET] if v[E_DETECTED] else v[E_PUSH],
    "return": lambda v: v[E_RETURN],
}


def criteria(v: list) -> dict:
    """Every entry of CRITERIA for the record `v` (a list: `ep.tolist()`)."""
    return {name: get(v) for name, get in CRITERIA.items()}


def batch_criteria(ep: np.ndarray) -> dict:
    """`criteria` for rows of records `ep` (B, size): name -> (array over the rows, its dtype),
    row by row the values `criteria` gives (tested through the vector env)."""
    masks = ep[:, E_PHASES].astype(np.int64)
    phases = np.empty(len(ep), object)
    phases[:] = [list(PHASE_LISTS[m]) for m in masks.tolist()]
    undetected = np.where(ep[:, E_DETECTED] > 0.5, ep[:, E_PUSH_UNDET], ep[:, E_PUSH])
    return {
        "phases": (phases, object), "is_success": (ep[:, E_SUCCESS] > 0.5, bool),
        "phases_complete": (ep[:, E_COMPLETE] > 0.5, bool),
        "held_samples": (ep[:, E_HELD].astype(np.int64), np.int64),
        "released": (ep[:, E_RELEASED] > 0.5, bool),
        "moved_cm": (ep[:, E_MOVED] / CM, np.float64),
        "phase3_not_reached": ((masks >> GRASP & 1) == 0, bool),
        "n_up": (ep[:, E_NUP], np.float64),
        "n_uv": (np.round(ep[:, E_NUV]).astype(np.int64), np.int64),
        "dx_cm": (np.abs(ep[:, E_DX]) / CM, np.float64),
        "dy_cm": (np.abs(ep[:, E_DY]) / CM, np.float64),
        "q_e": (ep[:, E_QE], np.float64), "q_e_angle": (ep[:, E_QE_PHI], np.float64),
        "q_e_torque": (ep[:, E_QE_M], np.float64),
        "push_impulse_ns": (ep[:, E_PUSH], np.float64),
        "push_undetected_ns": (undetected, np.float64),
        "return": (ep[:, E_RETURN], np.float64),
    }
