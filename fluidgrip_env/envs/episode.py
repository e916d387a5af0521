"""One env step in one compiled call: action -> references, the closed-loop sample, the episode's
bookkeeping (monitor, push impulse, criteria, reward terms, history) and the observation.

FluidGripEnv.step calls `step_sample` once; FluidGripVectorEnv calls `step_rows` (or
`step_rows_threaded`, on numba's threads), which run the same function row by row, so a batch row
is the single env bit for bit. What is left to Python
is what has to be Python: checking the action's shape and dtype (its values are checked and
clipped here), drawing sensor noise from the env's RNG, and building the info dict from the
arrays written here.

The episode's running state is one float64 array `ep` (layout below, then u_V[N], the true joint
torques M[N] and the true finger contacts[n]), beside the monitor's arrays
(`petri.GraspPetriNet`), the detection-delay queue and the history table.
"""

from __future__ import annotations

import math

from numba import njit, prange

from fluidgrip_env.closed_loop import (
    NOUT_SCALARS,
    OUT_DIRCHG,
    OUT_NVALVE,
    OUT_OK,
    OUT_QE_M,
    OUT_QE_PHI,
    OUT_UP,
    closed_loop_sample,
)
from fluidgrip_env.coordination.petri import advance
from fluidgrip_env.envs.encoding import clip_action, encode, map_action
from fluidgrip_env.jit import NO_RUNTIME

CM = 0.01  # m; the movement term is in cm (scenarios.CM, copied so that the compiled code
# depends only on the kernel sources compiled/cache.py watches)

# scalars of the episode state `ep`
# E_IN3: samples with every participating finger in phase 3; E_HELD: those of them in which each
# participating finger's true torque sum is within the hold tolerance of its planned one
(E_K, E_OK, E_UP, E_PUSH, E_DETECTED, E_PUSH_UNDET, E_ALL_TOUCHED, E_GRASPED, E_RELEASED, E_QE,
 E_QE_PHI, E_QE_M, E_NUV, E_NUP, E_RETURN, E_OBJ_X, E_OBJ_Y, E_REWARD, E_IN3, E_HELD) = range(20)
E_TERMS = 20  # then the reward terms, in TERMS order
TERMS = ("deviation", "valve", "pump", "movement", "grasp", "hold", "release")
NE_SCALARS = E_TERMS + len(TERMS)
# the task table `w`: the reward weights in TERMS order, then the hold tolerance (relative), the
# planned hold (samples: the hold reward is paid for at most these), and the planned grasp
# torque sum of each participating finger (N m)
W_HOLD_TOL = len(TERMS)
W_HOLD_N = W_HOLD_TOL + 1
W_MGRASP_F = W_HOLD_TOL + 2
# what step_sample returns
STEP_OK, STEP_FAILED, STEP_BAD_ACTION = 0, 1, 2
# entries of the int64 layout array `lay`
LAY_OX, LAY_OY, LAY_PUSH, LAY_CF, LAY_MHAT = range(5)
NLAY = 5
# the history table's columns, in order, with their widths in terms of (N joints, n fingers,
# n_p participating fingers); FluidGripEnv.history() splits the table by the same list
HISTORY = (("phi_s", "N"), ("m_s", "N"), ("phi", "N"), ("m", "N"), ("contact", "n"),
           ("true_contact", "n"), ("phase", "np"), ("u_p", 1), ("u_v", "N"), ("obj", 2),
           ("push", 1))


def episode_size(n_joints: int, n_fingers: int) -> int:
    return NE_SCALARS + 2 * n_joints + n_fingers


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
def finish(ep, phase, reached, k_sp, contact, flags, queue, hist, x, x_before, cs, cs_before, out,
           uv_new, phi_s, m_s, a, prev, part_fingers, part_joints, mgrasp_p, w, lay, first):
    """Everything after the plant's sample: failure roll-back, delayed flags, the monitor, the
    criteria and reward terms into `ep`, every finger's detected and true contact into the bool
    rows flags[0] and flags[1] (the info's, so that Python needs no comparison), the history
    row. Returns True if the sample failed (non-finite state or output: the state is rolled back
    and the episode terminates)."""
    N = phi_s.shape[0]
    n = queue.shape[1]
    ok = out[OUT_OK] >= 0.5  # the kernel checked the state and every output for NaN/inf
    if not ok:
        for i in range(x.shape[0]):
            x[i] = x_before[i]
        for i in range(cs.shape[0]):
            cs[i] = cs_before[i]
    ep[E_OK] = out[OUT_OK]  # 1.0, or the failure code (closed_loop.FAILURES)
    for i in range(a.shape[0]):
        prev[i] = a[i]
    cf = lay[LAY_CF]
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
    ox, oy = x[lay[LAY_OX]], x[lay[LAY_OY]]
    ddx, ddy = ox - ep[E_OBJ_X], oy - ep[E_OBJ_Y]
    move_cm = math.sqrt(ddx * ddx + ddy * ddy) / CM
    ep[E_OBJ_X], ep[E_OBJ_Y] = ox, oy
    e_uv, e_m, e_touch = NE_SCALARS, NE_SCALARS + N, NE_SCALARS + 2 * N
    q_phi = q_m = nv = dch = 0.0
    if ok:
        ep[E_UP] = out[OUT_UP]
        for q in range(N):
            ep[e_uv + q] = uv_new[q]
            ep[e_m + q] = out[NOUT_SCALARS + q]
        for f in range(n):
            ep[e_touch + f] = out[NOUT_SCALARS + N + f]
        # push impulse of the approach: until every finger has touched at the same time
        if ep[E_ALL_TOUCHED] < 0.5:
            ip = lay[LAY_PUSH]
            ep[E_PUSH] += x[ip] - x_before[ip]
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
    # a failed sample (rolled back) earns nothing: every term is 0
    if ok and all3:
        if ep[E_GRASPED] < 0.5:
            grasp = w[4]
            ep[E_GRASPED] = 1.0
        if ep[E_IN3] < w[W_HOLD_N]:
            s = 0.0
            npj = part_joints.shape[0]
            for j in range(npj):
                # closeness of M_hat to the grasp torque, exp(-((M_hat - M_grasp)/M_grasp)^2)
                r = (cs[lay[LAY_MHAT] + part_joints[j]] - mgrasp_p[j]) / mgrasp_p[j]
                s += math.exp(-(r * r))
            hold = w[5] * s / npj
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
    if ok and ep[E_GRASPED] > 0.5 and ep[E_RELEASED] < 0.5 and all5:
        release = w[6]
        ep[E_RELEASED] = 1.0
    t = E_TERMS
    ep[t], ep[t + 1], ep[t + 2], ep[t + 3] = -w[0] * dev, -w[1] * nv, -w[2] * dch, -w[3] * move_cm
    ep[t + 4], ep[t + 5], ep[t + 6] = grasp, hold, release
    reward = 0.0
    for i in range(len(TERMS)):
        reward += ep[t + i]
    ep[E_REWARD] = reward
    ep[E_RETURN] += reward
    for f in range(n):
        flags[0, f] = cs[cf + f] > 0.5
        flags[1, f] = ep[e_touch + f] > 0.5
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
        h[c], h[c + 1], h[c + 2] = ox, oy, ep[E_PUSH]
    return not ok


@njit(cache=True, **NO_RUNTIME)
def observe(ep, cs, phase, prev, src, scale, i_phase, obs_plan, ix, lo, hi, obs):
    """The observation after sample k (encoding.encode with the plan row and time of k)."""
    k_max = obs_plan.shape[0] - 1
    kk = min(int(ep[E_K]), k_max)
    encode(cs, src, scale, phase, i_phase, obs_plan[kk], prev, ep[E_UP], kk / k_max, ix, lo, hi,
           obs)


@njit(cache=True, **NO_RUNTIME)
def step_sample(a, x, cs, O, noise_phi, noise_p, uv_new, cw, sc, aux, stages, out, x_before,
                cs_before, phi_s, m_s, ep, phase, reached, k_sp, contact, flags, queue, hist, prev,
                obs, J, Jd, F, S, finger_of, first, ideal, stroke_p, mrange_p, part_joints,
                plan_phi, plan_m, part_fingers, mgrasp_p, w, lay, src, scale, i_phase, obs_plan,
                ix, lo, hi):
    """One env step with the compiled integrator: `encoding.clip_action`, `prepare`,
    `closed_loop_sample`, `finish`, `observe`. Arguments: the float64 action (clipped in place);
    the env's state and scratch arrays (all updated in place); its fixed tables. Returns
    STEP_OK, STEP_FAILED (the sample failed) or STEP_BAD_ACTION (a NaN or inf in the action:
    nothing else is touched)."""
    if not clip_action(a):
        return STEP_BAD_ACTION
    prepare(a, int(ep[E_K]), stroke_p, mrange_p, part_joints, plan_phi, plan_m, phi_s, m_s)
    for i in range(x.shape[0]):
        x_before[i] = x[i]
    for i in range(cs.shape[0]):
        cs_before[i] = cs[i]
    closed_loop_sample(x, cs, J, Jd, F, S, O, finger_of, first, phi_s, m_s, ideal, noise_phi,
                       noise_p, uv_new, cw, sc, aux, stages, out)
    failed = finish(ep, phase, reached, k_sp, contact, flags, queue, hist, x, x_before, cs,
                    cs_before, out, uv_new, phi_s, m_s, a, prev, part_fingers, part_joints,
                    mgrasp_p, w, lay, first)
    observe(ep, cs, phase, prev, src, scale, i_phase, obs_plan, ix, lo, hi, obs)
    return STEP_FAILED if failed else STEP_OK


@njit(cache=True, **NO_RUNTIME)
def step_row(j, rows, A, X, CS, O, NOISE_PHI, NOISE_P, UV, CW, SC, AUX, STAGES, OUT, XB, CSB,
             PHI_S, M_S, EP, PHASE, REACHED, K_SP, CONTACT, FLAGS, QUEUE, hist, PREV, OBS, J, Jd,
             F, S, finger_of, first, ideal, stroke_p, mrange_p, part_joints, plan_phi, plan_m,
             part_fingers, mgrasp_p, w, lay, src, scale, i_phase, obs_plan, ix, lo, hi):
    """`step_sample` for batch row rows[j] (action row j; every other batch array has one row
    per env; `hist` is shared and may have no rows)."""
    i = rows[j]
    step_sample(A[j], X[i], CS[i], O[i], NOISE_PHI[i], NOISE_P[i], UV[i], CW[i], SC[i], AUX[i],
                STAGES[i], OUT[i], XB[i], CSB[i], PHI_S[i], M_S[i], EP[i], PHASE[i], REACHED[i],
                K_SP[i], CONTACT[i], FLAGS[i], QUEUE[i], hist, PREV[i], OBS[i], J, Jd, F, S,
                finger_of, first, ideal, stroke_p, mrange_p, part_joints, plan_phi, plan_m,
                part_fingers, mgrasp_p, w, lay, src, scale, i_phase, obs_plan, ix, lo, hi)


@njit(cache=True, **NO_RUNTIME)
def step_rows(*args):
    """`step_row` for every j of the rows args[0], one after the other (arguments as
    step_row's after j)."""
    for j in range(args[0].shape[0]):
        step_row(j, *args)


@njit(cache=True, parallel=True)
def step_rows_threaded(*args):
    """`step_rows` on numba's threads (`numba.set_num_threads` before the call sets how many);
    compiled with the runtime, which the threads need. Each row reads the shared tables and
    writes only its own rows, so the result does not depend on the threads."""
    for j in prange(args[0].shape[0]):
        step_row(j, *args)
