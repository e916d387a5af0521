"""The action -> reference map and the observation encoding, compiled.

Called from the compiled env step (`episode.step_sample`, which FluidGripEnv and, row by row,
FluidGripVectorEnv run), and from FluidGripEnv's own helpers for batches of actions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from fluidgrip_env.jit import NO_RUNTIME

# entries of the int64 layout array `ix` of `encode`
IX_PHASE, IX_NPHASE, IX_PLAN, IX_PREV, IX_PUMP, IX_TIME = range(6)
NIX = 6


@njit(cache=True, **NO_RUNTIME)
def clip_action(a):
    """Clip the float64 action `a` to [-1, 1] in place; False (a untouched) if it holds NaN or
    inf."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(a.shape[0]):
        if a[i] < -1.0:
            a[i] = -1.0
        elif a[i] > 1.0:
            a[i] = 1.0
    return True


@njit(cache=True, **NO_RUNTIME)
def map_action(a, stroke, mrange, q, phi, m):
    """phi[q] = (a[:Np] + 1) / 2 * stroke and m[q] = a[Np:] * mrange (Np = stroke.size): the
    affine map of the action box onto the reference ranges of the joints q."""
    n = stroke.shape[0]
    for i in range(n):
        phi[q[i]] = (a[i] + 1.0) * 0.5 * stroke[i]
        m[q[i]] = a[n + i] * mrange[i]


@njit(cache=True, **NO_RUNTIME)
def map_action_rows(A, stroke, mrange, q, PHI, M):
    for j in range(A.shape[0]):
        map_action(A[j], stroke, mrange, q, PHI[j], M[j])


class ObsTables(NamedTuple):
    """How `encode` writes the observation (observation.ObservationLayout's tables): the
    entries of cs it reads and their scales, where each participating finger's phase goes,
    the plan rows (one per sample), the blocks' offsets (IX_*) and the bounds."""

    src: np.ndarray
    scale: np.ndarray
    i_phase: np.ndarray
    plan: np.ndarray
    ix: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


@njit(cache=True, **NO_RUNTIME)
def encode(cs, phase, prev, up, t, plan_row, tab, out):
    """Write the observation into `out` (float32) by the tables `tab` (ObsTables): the
    measured blocks cs[src] * scale, the phases (p - 1) / 4 at i_phase (0 for fingers that do
    not participate), the plan row, the previous action, the pump command `up` and the time
    `t`, each clipped to [lo, hi]."""
    src, scale, i_phase, ix, lo, hi = tab.src, tab.scale, tab.i_phase, tab.ix, tab.lo, tab.hi
    nm = src.shape[0]
    for i in range(nm):
        out[i] = cs[src[i]] * scale[i]
    p0 = ix[IX_PHASE]
    for i in range(ix[IX_NPHASE]):
        out[p0 + i] = 0.0
    for f in range(i_phase.shape[0]):
        out[i_phase[f]] = (phase[f] - 1) / 4.0
    p0 = ix[IX_PLAN]
    for i in range(plan_row.shape[0]):
        out[p0 + i] = plan_row[i]
    p0 = ix[IX_PREV]
    for i in range(prev.shape[0]):
        out[p0 + i] = prev[i]
    out[ix[IX_PUMP]] = up
    out[ix[IX_TIME]] = t
    for i in range(out.shape[0]):
        if out[i] < lo[i]:
            out[i] = lo[i]
        elif out[i] > hi[i]:
            out[i] = hi[i]
