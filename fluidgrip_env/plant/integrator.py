"""Fixed-step classical RK4 over one sample with the inputs held (eq. 17).

Fixed steps keep runs bit-reproducible; with the quasi-static pump line the stiffest remaining
modes (finger against the contact spring or a locked chamber, ~1.5e3 rad/s; contact and stop
dampers on the distal link, ~5e2 1/s) allow h = 1 ms inside RK4's stability region (docs/model.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fluidgrip_env.plant.dynamics import A_PL, NA, NSC, SC_PA, rhs


def make_work(n_joints: int, first: np.ndarray, state_size: int):
    """Scratch arrays for `integrate_sample`: (sc, aux, k1..k4 + stage in one (6, n) array)."""
    m_max = int(np.max(np.diff(first)))
    sc = np.zeros((NSC, max(n_joints, m_max * m_max)))
    aux = np.zeros(NA)
    stages = np.zeros((5, state_size))
    return sc, aux, stages


@njit(cache=True)
def integrate_sample(x, J, F, S, O, first, up, uv_prev, uv_now, h, nsub, sc, aux, stages):
    """Advance x in place over nsub RK4 steps of size h; leaves aux/sc at the final state."""
    n = x.shape[0]
    k1, k2, k3, k4, xs = stages[0], stages[1], stages[2], stages[3], stages[4]
    t = 0.0
    io_pl = n - 1
    for _ in range(nsub):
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
        t += h
    # outputs (contact torques, forces, line pressure) at the final state
    rhs(t, x, k1, J, F, S, O, first, up, uv_prev, uv_now, sc, aux)
    x[io_pl] = aux[A_PL]
    return sc[SC_PA]
