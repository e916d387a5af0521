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


def _get(p, path: str):
    for name in path.split("."):
        p = getattr(p, name)
    return p


# of the angle tolerance, the most that one shortest pulse may move a joint: below 1, so that
# the shortest pulse, opened at an error of one tolerance, stops short of the target
PULSE_SHARE = 0.9


def shortest_pulse(p: GripperParams, jp) -> float:
    """The joint's shortest valve pulse, a fraction of the sample: ControllerParams.
    valve_min_duty, cut so that the volume of one pulse at the largest pressure drop the line
    can put across the valve (the pump's stall pressure Q_max / G_P, into an empty chamber)
    moves the joint by at most PULSE_SHARE of the angle tolerance at its smallest displacement
    a0 (1 - c_a): V_min / a_min <= PULSE_SHARE e_phi (docs/model.md, FluidGrip-v7)."""
    h = p.hydraulics
    dp = h.pump_flow / h.pump_slip
    full = h.valve_conductance * dp / (dp * dp + h.p_cr * h.p_cr) ** 0.25
    a_min = jp.displacement * (1.0 - jp.displacement_taper)
    cap = PULSE_SHARE * p.controller.angle_tolerance * a_min / (p.sim.sample_time * full)
    return min(p.controller.valve_min_duty, cap)


# where each column comes from: a dotted path into GripperParams (`p`) or a function of it; a
# joint column's function also gets the JointParams `jp`, the joint's index in its finger `j`,
# its index in the hand `q`, the plan's grasp torques `mg` and K_R `k_r`
# (tests/test_packing.py: every column is declared once)
JOINT_SOURCES = {
    L.J_LEN: lambda p, jp, j, q, mg, k_r: jp.link_length,
    L.J_MASS: lambda p, jp, j, q, mg, k_r: jp.link_mass,
    L.J_INERTIA: lambda p, jp, j, q, mg, k_r: jp.link_mass * jp.link_length ** 2 / 12.0,
    L.J_A0: lambda p, jp, j, q, mg, k_r: jp.displacement,
    L.J_SPAN: lambda p, jp, j, q, mg, k_r: jp.stroke,
    L.J_V0: lambda p, jp, j, q, mg, k_r: jp.dead_volume,
    L.J_CA: lambda p, jp, j, q, mg, k_r: jp.compliance,
    L.J_TAPER_RATE: lambda p, jp, j, q, mg, k_r: jp.displacement_taper / jp.stroke,
    L.J_CA_INV: lambda p, jp, j, q, mg, k_r: 1.0 / jp.compliance,
    L.J_TAU0: lambda p, jp, j, q, mg, k_r: jp.return_torque,
    L.J_KE: lambda p, jp, j, q, mg, k_r: jp.return_stiffness,
    L.J_D: lambda p, jp, j, q, mg, k_r: jp.damping,
    L.J_ETOL_M: lambda p, jp, j, q, mg, k_r: p.controller.torque_tolerance[j],
    L.J_VOL_M: lambda p, jp, j, q, mg, k_r: p.controller.torque_volume[j],
    L.J_M_ON: lambda p, jp, j, q, mg, k_r: p.detection.on_torque[j],
    L.J_M_OFF: lambda p, jp, j, q, mg, k_r: p.detection.off_torque[j],
    L.J_MGRASP: lambda p, jp, j, q, mg, k_r: mg[q],
    L.J_KPOS: lambda p, jp, j, q, mg, k_r: mg[q] / p.controller.torque_overshoot,
    L.J_KR: lambda p, jp, j, q, mg, k_r: k_r,
    L.J_HOLDS_TORQUE: lambda p, jp, j, q, mg, k_r: float(p.plan.hold is None
                                                         or p.plan.hold[j] == "torque"),
    L.J_MINDUTY: lambda p, jp, j, q, mg, k_r: shortest_pulse(p, jp),
}
FINGER_SOURCES = {  # functions of the FingerParams
    L.F_BX: lambda f: f.base[0], L.F_BY: lambda f: f.base[1],
    L.F_MIRROR: lambda f: f.mirror, L.F_SPLAY: lambda f: f.splay,
}
SCALAR_SOURCES = {
    L.S_KV: "hydraulics.valve_conductance", L.S_PCR: "hydraulics.p_cr",
    L.S_QMAX: "hydraulics.pump_flow", L.S_GP: "hydraulics.pump_slip",
    L.S_TAUM_INV: lambda p: 1.0 / p.hydraulics.pump_lag, L.S_TAUV: "hydraulics.valve_time",
    L.S_PMIN: "hydraulics.p_min",
    L.S_RF: "contact.pad_radius", L.S_MUC: "contact.pad_friction",
    L.S_KT: "contact.pad_stiffness", L.S_CT: "contact.pad_damping",
    L.S_FFLOOR: "contact.pad_force_floor",
    L.S_TRELAX_INV: lambda p: 1.0 / p.contact.pad_relax_time,
    L.S_KSTOP: "contact.stop_stiffness", L.S_DSTOP: "contact.stop_damping",
    L.S_G: "contact.gravity", L.S_VTOL: "contact.stick_velocity",
    L.S_TSTICK: "contact.stick_time",
    L.S_TA: "sim.sample_time", L.S_NSUB: lambda p: int(p.sim.substeps),
    L.S_NCLEAR: "sim.substeps_clear", L.S_STOPMARGIN: "sim.stop_margin",
    L.S_REST: "sim.rest_fraction", L.S_HLAMBDA: "sim.step_limit",
    L.S_PBOUND: "sim.pressure_bound", L.S_WBOUND: "sim.joint_speed_bound",
    L.S_VBOUND: "sim.object_speed_bound", L.S_DBOUND: "sim.penetration_bound",
    L.S_ETOL_PHI: "controller.angle_tolerance", L.S_KEEP: "controller.keep_open",
    L.S_WTORQUE: "controller.torque_weight", L.S_REVERSE: "controller.reverse_ratio",
    L.S_FLOWGAIN: "controller.flow_gain", L.S_KI: "controller.integral_gain",
    L.S_PGUARD: "controller.p_guard_low", L.S_ETOL_REL: "controller.torque_tolerance_rel",
    L.S_TDEAD: "controller.torque_deadband", L.S_SYMM: "controller.compliance_raise",
    L.S_FLOWGAIN_POS: "controller.position_flow_gain",
    L.S_KEEP_POS: "controller.position_keep_open",
    L.S_PLIMIT: "controller.position_torque_limit",
    L.S_OFFN: lambda p: int(p.detection.off_samples), L.S_QE_GUARD: "metrics.angle_guard",
    L.S_BLANK_OPEN: lambda p: float(p.detection.blank_open_valve),
    L.S_KI_POS: "controller.position_integral_gain",
    L.S_MINDUTY: "controller.valve_min_duty",
    L.S_ETOL_FREE: lambda p: (p.controller.angle_tolerance if p.controller.free_angle_tolerance
                              is None else p.controller.free_angle_tolerance),
    L.S_FLOWGAIN_FREE: lambda p: (p.controller.position_flow_gain
                                  if p.controller.free_flow_gain is None
                                  else p.controller.free_flow_gain),
    L.S_BUMPLESS: lambda p: float(p.controller.bumpless_hold),
    L.S_RELEASE_BAND: "controller.release_band",
}
OBJECT_SOURCES = {  # ObjectParams paths; O_SUBSTEPS is 1 here (see object_array)
    L.O_R: "radius", L.O_X: lambda o: o.position[0], L.O_Y: lambda o: o.position[1],
    L.O_M: "mass", L.O_K: "stiffness", L.O_C: "damping", L.O_MUS: "static_friction",
    L.O_MUK: "kinetic_friction", L.O_SUBSTEPS: lambda o: 1.0,
}


def _fill(row, sources, *args) -> None:
    for col, src in sources.items():
        row[col] = _get(args[0], src) if isinstance(src, str) else src(*args)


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
        _fill(F[i], FINGER_SOURCES, f)
        for j, jp in enumerate(f.joints):
            finger_of[q] = i
            _fill(J[q], JOINT_SOURCES, p, jp, j, q, grasp_torque, k_r)
            q += 1
    first[n] = N
    S = np.zeros(L.NS)
    _fill(S, SCALAR_SOURCES, p)
    return Packed(J, F, S, finger_of, first)


def object_array(o: ObjectParams) -> np.ndarray:
    """The object's kernel row, with the fixed step (O_SUBSTEPS = 1): right for the paper's and
    the random objects; the simulation puts each object's own multiple in."""
    a = np.zeros(L.NO)
    _fill(a, OBJECT_SOURCES, o)
    return a
