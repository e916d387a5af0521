"""Fixed-step classical RK4 over one sample with the inputs held (eq. 17).

Fixed steps keep runs bit-reproducible. With the quasi-static pump line the stiffest mode along
the paper's runs is a distal joint resting on its stop (|lambda| ~ 1.6e3 1/s, damped), where RK4
needs at least 29.2 steps per 50 ms sample and 32 leave |R(h lambda)| = 0.64; clear of the stops
the stiffest mode needs 19, and the closed loop takes 23 there (`closed_loop_sample`), a count set
by agreement with the Radau reference, not by stability (docs/model.md, section 5).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fluidgrip_env.layout import (
    X_NU,
    X_OMEGA,
    X_OVX,
    X_OVY,
    X_OX,
    X_OY,
    X_PLINE,
    X_PUMPED,
    X_PUSH,
    X_VOLUME,
    X_XI,
    at,
)
from fluidgrip_env.plant.dynamics import A_PL, KERNEL, NA, NSC, rhs
from fluidgrip_env.plant.layout import (
    ATOL_NU,
    ATOL_OMEGA,
    ATOL_PHI,
    ATOL_POS,
    ATOL_PUMPED,
    ATOL_PUSH,
    ATOL_VEL,
    ATOL_VOLUME,
    ATOL_XI,
    J_SPAN,
    S_TAUV,
)


def make_work(n_joints: int, first: np.ndarray, state_size: int):
    """Scratch arrays for `integrate_sample`: (sc, aux, stages); the (6, n) stages hold k1..k4,
    the stage state and the backup of a sample that may be integrated again."""
    m_max = int(np.max(np.diff(first)))
    sc = np.zeros((NSC, max(n_joints, m_max * m_max)))
    aux = np.zeros(NA)
    stages = np.zeros((6, state_size))
    return sc, aux, stages


@njit(**KERNEL)
def ramp_steps(ta, tv, nsub):
    """Steps on the valve ramp [0, tv] out of nsub over [0, ta], in proportion to its length,
    at least two on it (where nsub allows) and at least one after it: RK4 then never steps across
    the ramp's end (its kink), nor over a whole opening or closing of a valve in one step. By
    proportion alone the 3 ms ramp got one step at 25 steps a sample and fewer, and that step was
    what broke the agreement with the Radau reference there (docs/model.md, section 5)."""
    if nsub < 2 or tv <= 0.0:
        return 0
    if tv >= ta:
        return nsub
    return min(max(int(round(nsub * tv / ta)), 2), nsub - 1)


@njit(**KERNEL)
def stop_clearance(x, J, n_joints):
    """Smallest distance (rad) of a joint angle from its stops; negative when one is on a stop,
    -inf for a non-finite angle (a diverged state never passes for a clear one)."""
    c = np.inf
    for q in range(n_joints):
        if not math.isfinite(x[q]):
            return -np.inf
        c = min(c, x[q], J[q, J_SPAN] - x[q])
    return c


@njit(**KERNEL)
def rest_candidate(x, n_joints, ta, frac):
    """The part of `at_rest` that needs no evaluation: the angles' and the object position's
    rates are states themselves (the joint and object velocities). Every test is written as
    `<=`, so that a NaN is never at rest."""
    N = n_joints
    iom = at(X_OMEGA, N, 0)
    for q in range(N):
        if not abs(x[iom + q]) * ta <= frac * ATOL_PHI:
            return False
    return (abs(x[at(X_OVX, N, 0)]) * ta <= frac * ATOL_POS
            and abs(x[at(X_OVY, N, 0)]) * ta <= frac * ATOL_POS)


@njit(**KERNEL)
def at_rest(dx, n_joints, ta, frac):
    """True if, at the rates dx, one sample of length ta moves no state by more than frac times
    its absolute tolerance in the Radau reference (layout.ATOL_*; the line-pressure entry is no
    state). With the inputs held over the sample (no valve ramp) the plant is then autonomous
    and within ~frac * ATOL of a fixed point: a plant at rest (closed_loop_sample). A NaN rate
    is no rest."""
    N = n_joints
    iom, ivol, ixi = at(X_OMEGA, N, 0), at(X_VOLUME, N, 0), at(X_XI, N, 0)
    for q in range(N):
        if not (abs(dx[q]) * ta <= frac * ATOL_PHI
                and abs(dx[iom + q]) * ta <= frac * ATOL_OMEGA
                and abs(dx[ivol + q]) * ta <= frac * ATOL_VOLUME
                and abs(dx[ixi + q]) * ta <= frac * ATOL_XI):
            return False
    return (abs(dx[at(X_NU, N, 0)]) * ta <= frac * ATOL_NU
            and abs(dx[at(X_OX, N, 0)]) * ta <= frac * ATOL_POS
            and abs(dx[at(X_OY, N, 0)]) * ta <= frac * ATOL_POS
            and abs(dx[at(X_OVX, N, 0)]) * ta <= frac * ATOL_VEL
            and abs(dx[at(X_OVY, N, 0)]) * ta <= frac * ATOL_VEL
            and abs(dx[at(X_PUMPED, N, 0)]) * ta <= frac * ATOL_PUMPED
            and abs(dx[at(X_PUSH, N, 0)]) * ta <= frac * ATOL_PUSH)


@njit(**KERNEL)
def integrate_sample(x, plant, u, ta, nsub, work):
    """Advance x in place over [0, ta] in nsub RK4 steps of the plant (bundles.Plant) with the
    inputs `u` held (bundles.Held); leaves the scratch `work` (bundles.Scratch: sc, aux) at the
    final state and returns the smallest stop clearance (stop_clearance) over the step ends.
    nsub = 0 is one evaluation at x: its rates in work.stages[0], the outputs in aux/sc.

    The valve openings are linear ramps that end at t = valve_time: the steps are sized so that
    one step ends there (ramp_steps), since a kink inside a step costs RK4 its order.

    Each stage starts the line-pressure Newton (held in the state's last entry, whose rate is 0)
    from the pressures of the stages before it, extrapolated linearly to the stage's time: along
    the uncoordinated plan of scenario 1 that leaves 1.3 residual evaluations per solve, against
    2.9 from the step's start value. Where it starts changes the result only within Newton's
    tolerance (dynamics.solve_flow), and only through the sample's own evaluations, so the
    trajectory is still a function of the state at the sample's start.
    """
    J, S, first = plant.J, plant.S, plant.first
    sc, aux, stages = work
    n = x.shape[0]
    k1, k2, k3, k4, xs = stages[0], stages[1], stages[2], stages[3], stages[4]
    io_pl = at(X_PLINE, first[first.shape[0] - 1], 0)
    tv = S[S_TAUV]
    na = ramp_steps(ta, tv, nsub)
    ha = min(tv, ta) / na if na > 0 else 0.0
    hb = (ta - na * ha) / (nsub - na) if nsub > na else 0.0
    nq = first[first.shape[0] - 1]
    clear = np.inf
    t = 0.0
    h = 0.0
    p1 = 0.0
    p3 = 0.0
    hprev = 1.0
    # one loop over the 4 nsub stage evaluations and the final one, so that the compiled code
    # holds one copy of rhs, inlined (dynamics.INLINE)
    for e in range(4 * nsub + 1):
        istep = e // 4
        st = e - 4 * istep
        if istep == nsub:
            # outputs (contact torques, forces, line pressure) at the final state
            xin, k, te = x, k1, ta
        elif st == 0:
            if istep < na:
                h = ha
                t = ha * istep
            else:
                h = hb
                t = na * ha + hb * (istep - na)
            xin, k, te = x, k1, t
        elif st == 1:
            xin, k, te = xs, k2, t + 0.5 * h
        elif st == 2:
            xin, k, te = xs, k3, t + 0.5 * h
        else:
            xin, k, te = xs, k4, t + h
        rhs(te, xin, k, plant, u, sc, aux, 0 < e)
        if istep == nsub:
            break
        if st == 0:
            p1 = aux[A_PL]
            for i in range(n):
                xs[i] = x[i] + 0.5 * h * k1[i]
            # Newton's start (docstring): k2 lies h/2 after k1, the last step's k3 hprev/2
            # before it
            xs[io_pl] = p1 + (p1 - p3) * (h / hprev) if istep > 0 else p1
        elif st == 1:
            for i in range(n):
                xs[i] = x[i] + 0.5 * h * k2[i]
            xs[io_pl] = aux[A_PL]
        elif st == 2:
            for i in range(n):
                xs[i] = x[i] + h * k3[i]
            p3 = aux[A_PL]
            hprev = h
            xs[io_pl] = 2.0 * p3 - p1  # k4 lies as far after k3 as k3 after k1
        else:
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            x[io_pl] = aux[A_PL]  # Newton's start value for the next step, not a dynamic state
            clear = min(clear, stop_clearance(x, J, nq))
    x[io_pl] = aux[A_PL]
    return clear
