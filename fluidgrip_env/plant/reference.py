"""Reference integration of one sample with scipy's Radau, over the same `rhs` as production.

Used by the fidelity tests and by `FluidGripEnv(integrator="radau")`. The interval is split where
the valve ramps end (their only kink inside a sample); contacts, stops and stick-slip switch inside
`rhs` and are handled by Radau's error control.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.dynamics import A_PL, rhs
from fluidgrip_env.plant.layout import S_TA, S_TAUV


def atol_vector(n_joints: int) -> np.ndarray:
    """Absolute tolerances per state, ~1e-6 of each state's working scale (layout.ATOL_*)."""
    N = n_joints
    return np.concatenate([
        np.full(N, L.ATOL_PHI), np.full(N, L.ATOL_OMEGA), np.full(N, L.ATOL_VOLUME),
        np.full(N, L.ATOL_XI), [L.ATOL_NU], [L.ATOL_POS] * 2, [L.ATOL_VEL] * 2,
        [L.ATOL_PUMPED], [L.ATOL_PUSH],
        [1e3],  # line-pressure start value (derivative zero)
    ])


def integrate_sample_radau(x, plant, u, sc, aux, rtol: float = 1e-8):
    """Advance x in place over one sample of the plant (bundles.Plant) with the inputs `u` held
    (bundles.Held) with Radau; leaves sc/aux at the final state."""
    dx = np.zeros_like(x)

    def f(t, y):
        out = np.empty_like(y)
        rhs(t, y, out, plant, u, sc, aux)
        return out

    S = plant.S
    ta = S[S_TA]
    tv = min(S[S_TAUV], ta)
    atol = atol_vector(int(plant.first[-1]))
    y = x.copy()
    for t0, t1 in ((0.0, tv), (tv, ta)):
        if t1 <= t0:
            continue
        sol = solve_ivp(f, (t0, t1), y, method="Radau", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"Radau failed on [{t0}, {t1}]: {sol.message}")
        y = sol.y[:, -1]
    x[:] = y
    rhs(ta, x, dx, plant, u, sc, aux)
    x[-1] = aux[A_PL]
