"""The observation's layout: its blocks with their bounds, and the tables that encode it.

Only what the real gripper knows (the env docstring's table is the contract): measured angles,
velocity estimates, chamber and line pressures, the detector's torque estimates and contacts,
the monitor's phases, the plan ahead, the previous action, the pump command and the time.
`ObservationLayout` declares the blocks once; the compiled encoder (`encoding.encode`) reads
the tables made here: the measured blocks are one scaled gather from the controller state, the
plan blocks one row of a table made for every sample (the plan is fixed for the env's life).
To add an observation, add a block here and fill it in `encoding.encode`.
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.envs import encoding as enc

P_SCALE = 5.0e5          # Pa per observation unit of pressure
OMEGA_BOUND = 100.0      # rad/s
PRESSURE_BOUND = (-1.0, 4.0)  # in P_SCALE units: -5 bar .. 20 bar, beyond anything the pump makes
TORQUE_BOUND = 50.0      # in units of M_grasp of the joint
ANGLE_BOUND = (-0.5, 2.5)  # rad; the stops hold the joints within about [-0.02, 1.6]


class ObservationLayout:
    """Blocks, bounds and encoding tables of the observation for N joints, n fingers, the
    participating fingers and joints, the plan (phi, torque: (k_max, N)) and its M_grasp,
    with `lookahead` plan samples beyond the present one."""

    def __init__(self, N: int, n: int, n_action: int, part_fingers, plan_phi, plan_torque,
                 m_grasp, lookahead: int):
        La = lookahead
        lo, hi = [], []
        self.slices: dict[str, slice] = {}

        def block(name, size, a, b):
            start = sum(len(v) for v in lo)
            self.slices[name] = slice(start, start + size)
            lo.append(np.full(size, a))
            hi.append(np.full(size, b))

        block("angle", N, *ANGLE_BOUND)
        block("velocity", N, -OMEGA_BOUND, OMEGA_BOUND)
        block("pressure", N, *PRESSURE_BOUND)
        block("line_pressure", 1, *PRESSURE_BOUND)
        block("torque_estimate", N, -TORQUE_BOUND, TORQUE_BOUND)
        block("contact", n, 0.0, 1.0)
        block("phase", n, 0.0, 1.0)
        block("plan_angle", N * (La + 1), *ANGLE_BOUND)
        block("plan_torque", N * (La + 1), -TORQUE_BOUND, TORQUE_BOUND)
        block("previous_action", n_action, -1.0, 1.0)
        block("pump_command", 1, -1.0, 1.0)
        block("time", 1, 0.0, 1.0)
        self.lo = np.concatenate(lo).astype(np.float32)
        self.hi = np.concatenate(hi).astype(np.float32)
        sl = self.slices
        # the measured blocks: one gather from the controller state, scaled
        o, w = CONTROL.offsets(N, n), CONTROL.widths(N, n)
        self.src = np.concatenate([np.arange(o[b], o[b] + w[b])
                                   for b in ("phim", "omm", "pam", "plm", "mhat", "contact")])
        self.scale = np.concatenate([np.ones(2 * N), np.full(N + 1, 1.0 / P_SCALE),
                                     1.0 / m_grasp, np.ones(n)])
        assert sl["contact"].stop == self.src.size == sl["phase"].start
        # the plan blocks: one row per sample, padded past k_max with the last sample
        pad = np.repeat(plan_phi[-1:], La + 1, axis=0)
        phi = np.concatenate([plan_phi, pad])
        padm = np.repeat(plan_torque[-1:], La + 1, axis=0)
        m = np.concatenate([plan_torque, padm]) / m_grasp
        K = plan_phi.shape[0] + 1
        self.plan = np.stack([np.concatenate([phi[k:k + La + 1].ravel(), m[k:k + La + 1].ravel()])
                              for k in range(K)]).astype(np.float32)
        assert sl["plan_angle"].stop == sl["plan_torque"].start  # one block, one row copy
        self.i_phase = sl["phase"].start + np.asarray(part_fingers)
        ix = np.zeros(enc.NIX, np.int64)
        ix[enc.IX_PHASE], ix[enc.IX_NPHASE] = sl["phase"].start, n
        ix[enc.IX_PLAN], ix[enc.IX_PREV] = sl["plan_angle"].start, sl["previous_action"].start
        ix[enc.IX_PUMP], ix[enc.IX_TIME] = sl["pump_command"].start, sl["time"].start
        self.ix = ix
