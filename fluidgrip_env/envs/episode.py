"""One env step in one compiled call: action -> references, the closed-loop sample, the episode's
bookkeeping (monitor, push impulse, criteria, reward terms, history) and the observation.

FluidGripEnv.step calls `step_sample` once; FluidGripVectorEnv calls `step_rows` (or
`step_rows_threaded`, on numba's threads), which run the same function row by row, so a batch row
is the single env bit for bit. What is left to Python
is what has to be Python: checking the action's shape and dtype (its values are checked and
clipped here), drawing sensor noise from the env's RNG, and building the info dict from the
arrays written here.

The episode's running state is the task's record `ep` (`task.py`: its layout, the criteria and the
reward terms), beside the monitor's arrays (`petri.GraspPetriNet`), the detection-delay queue and
the history table.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from fluidgrip_env.coordination.petri import advance
from fluidgrip_env.envs.encoding import ObsTables, clip_action, encode, map_action
from fluidgrip_env.jit import NO_RUNTIME
from fluidgrip_env.layout import at
from fluidgrip_env.plant.bundles import Plant, Scratch
from fluidgrip_env.simulation.sample import OUT_OK, Detector, Noise, Reference, closed_loop_sample
from fluidgrip_env.task import (
    E_K,
    E_OBJ_X,
    E_OBJ_Y,
    E_OK,
    E_PUSH,
    E_UP,
    EP_CONTACT,
    EP_M,
    EP_PHASE,
    EP_TOUCH,
    EP_UV,
    LAY_CF,
    record,
)

# what step_sample returns
STEP_OK, STEP_FAILED, STEP_BAD_ACTION = 0, 1, 2
# the history table's columns, in order, with their widths in terms of (N joints, n fingers,
# n_p participating fingers); FluidGripEnv.history() splits the table by the same list
HISTORY = (("phi_s", "N"), ("m_s", "N"), ("phi", "N"), ("m", "N"), ("contact", "n"),
           ("true_contact", "n"), ("phase", "np"), ("u_p", 1), ("u_v", "N"), ("obj", 2),
           ("push", 1))


class StepState(NamedTuple):
    """The arrays one env's step reads and writes in place: FluidGripEnv holds one;
    FluidGripVectorEnv holds the same fields with a leading row axis (but one shared `hist`)."""

    x: np.ndarray          # plant state (plant.layout)
    cs: np.ndarray         # controller and detection state (control.layout)
    O: np.ndarray          # the object's row (plant.layout O_*)
    noise_phi: np.ndarray  # this sample's sensor noise, drawn by the caller: angles, rad
    noise_p: np.ndarray    # and pressures, Pa
    uv_new: np.ndarray     # scratch of the closed-loop sample (simulation.sample.Workspace) ...
    cw: np.ndarray
    sc: np.ndarray
    aux: np.ndarray
    stages: np.ndarray
    out: np.ndarray        # ... and its outputs (simulation.sample OUT_*)
    x_before: np.ndarray   # x and cs at the sample's start, for the roll-back of a failure
    cs_before: np.ndarray
    phi_s: np.ndarray      # this sample's references w_s
    m_s: np.ndarray
    ep: np.ndarray         # the task's episode record (task.E_*)
    phase: np.ndarray      # the monitor (petri.GraspPetriNet's arrays)
    reached: np.ndarray
    k_sp: np.ndarray
    contact: np.ndarray
    flags: np.ndarray      # detected and true contact per finger, for the info
    queue: np.ndarray      # detection delay FIFO
    hist: np.ndarray       # the history table (no rows: not recorded)
    prev: np.ndarray       # the previous action
    obs: np.ndarray        # the observation written at the step's end


class StepTables(NamedTuple):
    """What one env's step only reads: fixed for the env's life."""

    J: np.ndarray          # joint, detector, finger and scalar parameter tables (plant.layout)
    Jd: np.ndarray
    F: np.ndarray
    S: np.ndarray
    finger_of: np.ndarray
    first: np.ndarray
    ideal: bool            # detection="ideal": the true contacts instead of the detector's
    stroke_p: np.ndarray   # the action map of the participating joints (encoding.map_action)
    mrange_p: np.ndarray
    part_joints: np.ndarray
    plan_phi: np.ndarray   # the plan w_r, (k_max, N)
    plan_m: np.ndarray
    part_fingers: np.ndarray
    mgrasp_p: np.ndarray   # M_grasp of the participating joints
    w: np.ndarray          # the task table (task.W_*)
    lay: np.ndarray        # indices into x and cs (task.LAY_*)
    src: np.ndarray        # the observation encoding (encoding.encode)
    scale: np.ndarray
    i_phase: np.ndarray
    obs_plan: np.ndarray
    ix: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def history_width(n_joints: int, n_fingers: int, n_part: int) -> int:
    w = {"N": n_joints, "n": n_fingers, "np": n_part}
    return sum(w.get(s, s) for _, s in HISTORY)


@njit(cache=True, **NO_RUNTIME)
def prepare(a, k, stroke_p, mrange_p, part_joints, plan_phi, plan_m, phi_s, m_s):
    """The references w_s of sample k: the plan's row for every joint (k clamped to the plan),
    then the action's affine map over the participating joints."""
    kk = min(k, plan_phi.shape[0] - 1)
    for q in range(phi_s.shape[0]):
        phi_s[q] = plan_phi[kk, q]
        m_s[q] = plan_m[kk, q]
    map_action(a, stroke_p, mrange_p, part_joints, phi_s, m_s)


@njit(cache=True, **NO_RUNTIME)
def finish(a, s, t):
    """Everything after the plant's sample: failure roll-back, delayed flags, the monitor, the
    criteria and reward terms into `ep`, every finger's detected and true contact into the bool
    rows flags[0] and flags[1] (the vector env's info and the history's), the detected contact
    and the phases into `ep` too (the single env's info reads the record as one list), the
    history row. Returns True if the sample failed (non-finite state or output: the state is
    rolled back and the episode terminates)."""
    ep, phase, reached, k_sp, contact = s.ep, s.phase, s.reached, s.k_sp, s.contact
    flags, queue, hist, x, x_before, cs = s.flags, s.queue, s.hist, s.x, s.x_before, s.cs
    cs_before, out, phi_s, m_s, prev = s.cs_before, s.out, s.phi_s, s.m_s, s.prev
    part_fingers = t.part_fingers
    N = phi_s.shape[0]
    n = queue.shape[1]
    ok = out[OUT_OK] >= 0.5  # the kernel checked the state and every output for NaN/inf
    if not ok:
        for i in range(x.shape[0]):
            x[i] = x_before[i]
        for i in range(cs.shape[0]):
            cs[i] = cs_before[i]
    ep[E_OK] = out[OUT_OK]  # 1.0, or the failure code (simulation.sample.FAILURES)
    for i in range(a.shape[0]):
        prev[i] = a[i]
    cf = t.lay[LAY_CF]
    d = queue.shape[0]
    if d > 0:
        # the flags reach the controller d samples late: a FIFO of d rows
        for f in range(n):
            now = cs[cf + f]
            cs[cf + f] = queue[0, f]
            for r in range(d - 1):
                queue[r, f] = queue[r + 1, f]
            queue[d - 1, f] = now
    nf = part_fingers.shape[0]
    any_contact = False  # `contact` gets the participating fingers' detected flags
    for j in range(nf):
        contact[j] = cs[cf + part_fingers[j]] > 0.5
        any_contact = any_contact or contact[j]
    k = int(ep[E_K]) + 1
    all3, all5 = advance(phase, contact, reached, k_sp, k)
    ep[E_K] = k
    record(s, t, ok, all3, all5, any_contact)  # the task's criteria and reward terms
    e_uv, e_m, e_touch = at(EP_UV, N, n), at(EP_M, N, n), at(EP_TOUCH, N, n)
    e_contact, e_phase = at(EP_CONTACT, N, n), at(EP_PHASE, N, n)
    for f in range(n):
        flags[0, f] = cs[cf + f] > 0.5
        flags[1, f] = ep[e_touch + f] > 0.5
        ep[e_contact + f] = 1.0 if flags[0, f] else 0.0
    for f in range(nf):
        ep[e_phase + f] = phase[f]
    j = k - 1
    if j < hist.shape[0]:
        h = hist[j]
        c = 0
        for q in range(N):
            h[c + q] = phi_s[q]
            h[c + N + q] = m_s[q]
            h[c + 2 * N + q] = x[q]
            h[c + 3 * N + q] = ep[e_m + q]
        c += 4 * N
        for f in range(n):
            h[c + f] = 1.0 if flags[0, f] else 0.0
            h[c + n + f] = 1.0 if flags[1, f] else 0.0
        c += 2 * n
        for f in range(nf):
            h[c + f] = phase[f]
        c += nf
        h[c] = ep[E_UP]
        c += 1
        for q in range(N):
            h[c + q] = ep[e_uv + q]
        c += N
        h[c], h[c + 1], h[c + 2] = ep[E_OBJ_X], ep[E_OBJ_Y], ep[E_PUSH]
    return not ok


@njit(cache=True, **NO_RUNTIME)
def observe(ep, cs, phase, prev, tab, obs):
    """The observation after sample k (encoding.encode by the tables `tab`, ObsTables, with
    the plan row and time of k)."""
    k_max = tab.plan.shape[0] - 1
    kk = min(int(ep[E_K]), k_max)
    encode(cs, phase, prev, ep[E_UP], kk / k_max, tab.plan[kk], tab, obs)


@njit(cache=True, **NO_RUNTIME)
def obs_tables(t):
    """The observation's tables of the StepTables `t`."""
    return ObsTables(t.src, t.scale, t.i_phase, t.obs_plan, t.ix, t.lo, t.hi)


# inlined into step_sample, so that the split adds no call to the compiled step; the Radau
# step calls them from Python
@njit(cache=True, inline="always", **NO_RUNTIME)
def begin_sample(a, s, t):
    """A step's part before the closed loop: `encoding.clip_action` (False for a NaN or inf in
    the action, and nothing else touched), `prepare`, and the state kept for a rollback."""
    if not clip_action(a):
        return False
    prepare(a, int(s.ep[E_K]), t.stroke_p, t.mrange_p, t.part_joints, t.plan_phi, t.plan_m,
            s.phi_s, s.m_s)
    for i in range(s.x.shape[0]):
        s.x_before[i] = s.x[i]
    for i in range(s.cs.shape[0]):
        s.cs_before[i] = s.cs[i]
    return True


@njit(cache=True, inline="always", **NO_RUNTIME)
def end_sample(a, s, t):
    """A step's part after the closed loop: `finish` and `observe`; True where it failed."""
    failed = finish(a, s, t)
    observe(s.ep, s.cs, s.phase, s.prev, obs_tables(t), s.obs)
    return failed


@njit(cache=True, **NO_RUNTIME)
def step_sample(a, s, t):
    """One env step with the compiled integrator: `begin_sample`, `closed_loop_sample`,
    `end_sample`. Arguments: the float64 action (clipped in place), the env's StepState `s`
    (updated in place) and StepTables `t`. Returns STEP_OK, STEP_FAILED (the sample failed) or
    STEP_BAD_ACTION (a NaN or inf in the action: nothing else is touched)."""
    if not begin_sample(a, s, t):
        return STEP_BAD_ACTION
    closed_loop_sample(s.x, s.cs, Plant(t.J, t.F, t.S, s.O, t.first),
                       Detector(t.Jd, t.finger_of, t.ideal), Reference(s.phi_s, s.m_s),
                       Noise(s.noise_phi, s.noise_p), s.uv_new, s.cw,
                       Scratch(s.sc, s.aux, s.stages), s.out)
    return STEP_FAILED if end_sample(a, s, t) else STEP_OK


@njit(cache=True, **NO_RUNTIME)
def step_row(j, rows, A, B, t):
    """`step_sample` for batch row rows[j]: action row j, the StepState of row rows[j] of the
    batch `B` (a StepState of row-stacked arrays; its `hist` is shared and may have no rows)."""
    i = rows[j]
    s = StepState(B.x[i], B.cs[i], B.O[i], B.noise_phi[i], B.noise_p[i], B.uv_new[i], B.cw[i],
                  B.sc[i], B.aux[i], B.stages[i], B.out[i], B.x_before[i], B.cs_before[i],
                  B.phi_s[i], B.m_s[i], B.ep[i], B.phase[i], B.reached[i], B.k_sp[i],
                  B.contact[i], B.flags[i], B.queue[i], B.hist, B.prev[i], B.obs[i])
    step_sample(A[j], s, t)


@njit(cache=True, **NO_RUNTIME)
def step_rows(rows, A, B, t):
    """`step_row` for every j of `rows`, one after the other."""
    for j in range(rows.shape[0]):
        step_row(j, rows, A, B, t)


@njit(cache=True, parallel=True)
def step_rows_threaded(rows, A, B, t):
    """`step_rows` on numba's threads (`numba.set_num_threads` before the call sets how many).
    Compiled with the runtime, which the threads need. Each row reads the shared tables and
    writes only its own rows, so the result does not depend on the threads."""
    for j in prange(rows.shape[0]):
        step_row(j, rows, A, B, t)
