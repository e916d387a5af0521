"""Invariants of a running env, measured after a step (for fuzzing, soak runs and tests)."""

from __future__ import annotations

import numpy as np

from fluidgrip_env.layout import STATE
from fluidgrip_env.plant.kinematics import finger_clearance


def resident_memory_kib() -> int:
    """This process's resident set size (VmRSS, Linux), KiB; -1 where /proc is missing."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return -1


def measure(env) -> dict:
    """Physical quantities to bound: pressures, speeds, penetration, fluid balance, observation
    clipping.

    `env` is a FluidGripEnv (unwrapped) right after reset() or step().
    """
    u = env.unwrapped
    sim = u.sim
    N = u.N
    o = STATE.offsets(N)
    x = sim.x
    pa = sim.sample_pressures()
    obj = u.object
    gap = finger_clearance(u.params, x[:N], (x[o["ox"]], x[o["oy"]]), obj.radius)
    lo, hi = u.obs_layout.lo, u.obs_layout.hi
    inf = np.full(lo.shape, np.inf, np.float32)
    raw = u.core.encode(-inf, inf)  # the observation before clipping
    return {
        "finite": bool(np.isfinite(x).all() and np.isfinite(raw).all()),
        "obs_clipped": bool(np.any(raw < lo) or np.any(raw > hi)),
        "p_max": float(pa.max()),
        "p_min": float(pa.min()),
        "penetration": float(max(0.0, -gap.min())),
        "penetration_rel": float(max(0.0, -gap.min()) / obj.radius),
        "fluid_error": float(abs(x[o["volume"]:o["volume"] + N].sum() - sim.v0_total
                                 - x[o["pumped"]])),
        "angle_min": float(x[:N].min()),
        "angle_max": float(x[:N].max()),
        "omega_max": float(np.abs(x[N:2 * N]).max()),
        "object_speed": float(np.hypot(x[o["ovx"]], x[o["ovy"]])),
    }


PATTERNS = ("uniform", "bang_bang", "constant", "alternate")


def action_pattern(pattern: str, rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """k extreme actions of size n: uniform, bang-bang per joint (20 % flips per step),
    constant +-1, or alternating signs every step."""
    if pattern == "uniform":
        return rng.uniform(-1, 1, (k, n))
    if pattern == "constant":
        return np.repeat(rng.choice([-1.0, 1.0], (1, n)), k, axis=0)
    if pattern == "alternate":
        a = rng.choice([-1.0, 1.0], n)
        return np.array([a if i % 2 == 0 else -a for i in range(k)])
    if pattern == "bang_bang":
        out = np.empty((k, n))
        cur = rng.choice([-1.0, 1.0], n)
        for i in range(k):
            cur = np.where(rng.random(n) < 0.2, -cur, cur)
            out[i] = cur
        return out
    raise ValueError(f"pattern must be one of {PATTERNS}, got {pattern!r}")
