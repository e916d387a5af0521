"""The parameters as the numba kernels read them: flat float64 arrays in `plant.layout`'s columns.

`pack` turns a `GripperParams` into them once per env; `object_array` makes an object's row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.plant import layout as L


@dataclass(frozen=True)
class Packed:
    """Flat arrays for the numba kernels (see plant.layout for the columns)."""

    joint: np.ndarray       # (N, L.NJ) float64
    finger: np.ndarray      # (n, L.NF) float64
    scalar: np.ndarray      # (L.NS,) float64
    finger_of: np.ndarray   # (N,) int64: finger index of each joint
    first: np.ndarray       # (n + 1,) int64: first joint of each finger, then N


def pack(p: GripperParams, grasp_torque) -> Packed:
    """`grasp_torque` (N,) are the plan's M_grasp, which set K_R of Q_e, the compliance of
    torque control and the force limit of position control."""
    n = len(p.fingers)
    N = p.n_joints
    J = np.zeros((N, L.NJ))
    F = np.zeros((n, L.NF))
    finger_of = np.zeros(N, dtype=np.int64)
    first = np.zeros(n + 1, dtype=np.int64)
    k_r = p.metrics.k_r(grasp_torque)
    q = 0
    for i, f in enumerate(p.fingers):
        first[i] = q
        F[i, L.F_BX], F[i, L.F_BY] = f.base
        F[i, L.F_MIRROR] = f.mirror
        F[i, L.F_SPLAY] = f.splay
        for j, jp in enumerate(f.joints):
            finger_of[q] = i
            row = J[q]
            row[L.J_LEN] = jp.link_length
            row[L.J_MASS] = jp.link_mass
            row[L.J_INERTIA] = jp.link_mass * jp.link_length ** 2 / 12.0
            row[L.J_A0] = jp.displacement
            row[L.J_SPAN] = jp.stroke
            row[L.J_V0] = jp.dead_volume
            row[L.J_CA] = jp.compliance
            row[L.J_TAPER_RATE] = jp.displacement_taper / jp.stroke
            row[L.J_CA_INV] = 1.0 / jp.compliance
            row[L.J_TAU0] = jp.return_torque
            row[L.J_KE] = jp.return_stiffness
            row[L.J_D] = jp.damping
            row[L.J_ETOL_M] = p.controller.torque_tolerance[j]
            row[L.J_VOL_M] = p.controller.torque_volume[j]
            row[L.J_M_ON] = p.detection.on_torque[j]
            row[L.J_M_OFF] = p.detection.off_torque[j]
            row[L.J_MGRASP] = grasp_torque[q]
            row[L.J_KPOS] = grasp_torque[q] / p.controller.torque_overshoot
            row[L.J_KR] = k_r
            q += 1
    first[n] = N
    h, c, ct, dt = p.hydraulics, p.contact, p.controller, p.detection
    S = np.zeros(L.NS)
    S[L.S_KV] = h.valve_conductance
    S[L.S_PCR] = h.p_cr
    S[L.S_QMAX] = h.pump_flow
    S[L.S_GP] = h.pump_slip
    S[L.S_TAUM_INV] = 1.0 / h.pump_lag
    S[L.S_TAUV] = h.valve_time
    S[L.S_PMIN] = h.p_min
    S[L.S_RF] = c.pad_radius
    S[L.S_MUC] = c.pad_friction
    S[L.S_KT] = c.pad_stiffness
    S[L.S_CT] = c.pad_damping
    S[L.S_FFLOOR] = c.pad_force_floor
    S[L.S_TRELAX_INV] = 1.0 / c.pad_relax_time
    S[L.S_KSTOP] = c.stop_stiffness
    S[L.S_DSTOP] = c.stop_damping
    S[L.S_G] = c.gravity
    S[L.S_VTOL] = c.stick_velocity
    S[L.S_TSTICK] = c.stick_time
    S[L.S_TA] = p.sim.sample_time
    S[L.S_NSUB] = int(p.sim.substeps)
    S[L.S_NCLEAR] = p.sim.substeps_clear
    S[L.S_STOPMARGIN] = p.sim.stop_margin
    S[L.S_REST] = p.sim.rest_fraction
    S[L.S_ETOL_PHI] = ct.angle_tolerance
    S[L.S_KEEP] = ct.keep_open
    S[L.S_WTORQUE] = ct.torque_weight
    S[L.S_REVERSE] = ct.reverse_ratio
    S[L.S_FLOWGAIN] = ct.flow_gain
    S[L.S_KI] = ct.integral_gain
    S[L.S_PGUARD] = ct.p_guard_low
    S[L.S_OFFN] = int(dt.off_samples)
    S[L.S_QE_GUARD] = p.metrics.angle_guard
    S[L.S_ETOL_REL] = ct.torque_tolerance_rel
    S[L.S_TDEAD] = ct.torque_deadband
    S[L.S_SYMM] = ct.compliance_raise
    S[L.S_FLOWGAIN_POS] = ct.position_flow_gain
    S[L.S_KEEP_POS] = ct.position_keep_open
    S[L.S_PLIMIT] = ct.position_torque_limit
    S[L.S_HLAMBDA] = p.sim.step_limit
    S[L.S_PBOUND] = p.sim.pressure_bound
    S[L.S_WBOUND] = p.sim.joint_speed_bound
    S[L.S_VBOUND] = p.sim.object_speed_bound
    S[L.S_DBOUND] = p.sim.penetration_bound
    return Packed(J, F, S, finger_of, first)


def object_array(o: ObjectParams) -> np.ndarray:
    """The object's kernel row, with the fixed step (O_SUBSTEPS = 1): right for the paper's and
    the random objects; FluidGripEnv puts each object's own multiple in."""
    a = np.zeros(L.NO)
    a[L.O_SUBSTEPS] = 1.0
    a[L.O_R] = o.radius
    a[L.O_X], a[L.O_Y] = o.position
    a[L.O_M] = o.mass
    a[L.O_K] = o.stiffness
    a[L.O_C] = o.damping
    a[L.O_MUS] = o.static_friction
    a[L.O_MUK] = o.kinetic_friction
    return a
