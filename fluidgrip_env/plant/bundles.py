"""The named bundles the plant's kernels take instead of long argument lists.

NamedTuples, which numba compiles to plain structs: a bundle built inside a kernel and passed to
an inlined callee costs nothing after LLVM's scalar replacement, so the machine code is that of
the separate arguments.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Plant(NamedTuple):
    """The plant's tables (plant.layout's columns) and the object's row."""

    J: np.ndarray      # per joint (J_*)
    F: np.ndarray      # per finger (F_*)
    S: np.ndarray      # scalars (S_*)
    O: np.ndarray      # the object (O_*)
    first: np.ndarray  # int64: finger f's joints are first[f] .. first[f + 1] - 1


class Held(NamedTuple):
    """The inputs held over a sample (eq. 17): the pump command and the valve commands of the
    previous and of this sample (an opening ramps from the one to the other)."""

    up: float
    uv_prev: np.ndarray
    uv_now: np.ndarray


class Scratch(NamedTuple):
    """The integrator's scratch (`integrator.make_work`): the right-hand side's rows (sc, SC_*)
    and outputs (aux, A_*), and the RK4 stages (k1..k4, the stage state, a backup)."""

    sc: np.ndarray
    aux: np.ndarray
    stages: np.ndarray


class Orifices(NamedTuple):
    """The valves a line pressure drives (dynamics.flow_residual): the chamber pressures and
    openings of the n joints, the orifice law's K_v and p_cr, and where each open valve's flow
    and its derivative go."""

    pa: np.ndarray
    s: np.ndarray
    n: int
    kv: float
    pcr: float
    qv: np.ndarray
    dqv: np.ndarray
