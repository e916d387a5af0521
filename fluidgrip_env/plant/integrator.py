"""Fixed-step classical RK4 over one sample with the inputs held (eq. 17).

Fixed steps keep runs bit-reproducible; with the quasi-static pump line the stiffest remaining
modes along the paper's runs (|lambda| <= 1.6e3 1/s: fingers on their stops or against the contact
spring, damped) leave |R(h lambda)| <= 0.6 at the default h ~ 1.56 ms (32 steps per sample); the
accuracy, not stability, sets the step (docs/model.md, section 5).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fluidgrip_env.plant.dynamics import A_PL, NA, NSC, SC_PA, rhs
from fluidgrip_env.plant.layout import S_TAUV


def make_work(n_joints: int, first: np.ndarray, state_size: int):
    """Scratch arrays for `integrate_sample`: (sc, aux, k1..k4 + stage in one (6, n) array)."""
    m_max = int(np.max(np.diff(first)))
    sc = np.zeros((NSC, max(n_joints, m_max * m_max)))
    aux = np.zeros(NA)
    stages = np.zeros((5, state_size))
    return sc, aux, stages


@njit(cache=True)
def ramp_steps(ta, tv, nsub):
    """Steps on the valve ramp [0, tv] out of nsub over [0, ta], in proportion to its length,
    at least one on each side: RK4 then never steps across the ramp's end (its kink)."""
    if nsub < 2 or tv <= 0.0:
        return 0
    if tv >= ta:
        return nsub
    return min(max(int(round(nsub * tv / ta)), 1), nsub - 1)


@njit(cache=True)
def integrate_sample(x, J, F, S, O, first, up, uv_prev, uv_now, ta, nsub, sc, aux, stages):
    """Advance x in place over [0, ta] in nsub RK4 steps; leaves aux/sc at the final state.

    The valve openings are linear ramps that end at t = valve_time: the steps are sized so that
    one step ends there (ramp_steps), since a kink inside a step costs RK4 its order.
    """
    n = x.shape[0]
    k1, k2, k3, k4, xs = stages[0], stages[1], stages[2], stages[3], stages[4]
    io_pl = n - 1
    tv = S[S_TAUV]
    na = ramp_steps(ta, tv, nsub)
    ha = min(tv, ta) / na if na > 0 else 0.0
    hb = (ta - na * ha) / (nsub - na) if nsub > na else 0.0
    for istep in range(nsub):
        if istep < na:
            h = ha
            t = ha * istep
        else:
            h = hb
            t = na * ha + hb * (istep - na)
        rhs(t, x, k1, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k1[i]
        rhs(t + 0.5 * h, xs, k2, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k2[i]
        rhs(t + 0.5 * h, xs, k3, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
        for i in range(n):
            xs[i] = x[i] + h * k3[i]
        rhs(t + h, xs, k4, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        x[io_pl] = aux[A_PL]  # Newton's start value for the next step, not a dynamic state
    # outputs (contact torques, forces, line pressure) at the final state
    rhs(ta, x, k1, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
    x[io_pl] = aux[A_PL]
    return sc[SC_PA]
