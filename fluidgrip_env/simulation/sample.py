"""One sample of the closed loop (paper Fig. 4): controller -> plant -> sensors -> detection.

`closed_loop_sample` is the plant's part of `env.step` (`envs/episode.py` wraps it): the controller
computes u[k] from y[k], C[k] and w_s[k]; the plant integrates over [k t_a, (k+1) t_a] with u held;
the sensors read y[k+1] (plus the noise the caller drew from the env's RNG); the detection updates
M_hat and C; the per-sample metric terms are written to `out`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from fluidgrip_env.control.controller import NCW as NCW_CONTROL
from fluidgrip_env.control.controller import control
from fluidgrip_env.control.detection import detect
from fluidgrip_env.control.layout import CONTROL, CS_PLM, CS_UP, CS_VALVE
from fluidgrip_env.jit import NO_RUNTIME
from fluidgrip_env.layout import X_OMEGA, X_OVX, X_OVY, X_PLINE, Layout, at
from fluidgrip_env.plant.bundles import Held
from fluidgrip_env.plant.dynamics import A_DMAX, A_PL, SC_FN, SC_PA, SC_TAUC
from fluidgrip_env.plant.integrator import (
    at_rest,
    integrate_sample,
    make_work,
    rest_candidate,
    stop_clearance,
)
from fluidgrip_env.plant.layout import (
    J_KR,
    J_MASS,
    O_C,
    O_K,
    O_M,
    O_R,
    O_SUBSTEPS,
    S_CT,
    S_DBOUND,
    S_HLAMBDA,
    S_KT,
    S_NCLEAR,
    S_NSUB,
    S_PBOUND,
    S_QE_GUARD,
    S_REST,
    S_STOPMARGIN,
    S_TA,
    S_VBOUND,
    S_WBOUND,
)

# the sample's outputs `out`: its scalars (indices OUT_*), then the true joint torques M (N),
# then per finger the true contact flag and the total normal force (n each)
OUTPUTS = Layout("out", (("up", 1), ("nvalve", 1), ("dirchg", 1), ("qe_phi", 1), ("qe_m", 1),
                         ("pl", 1), ("ok", 1), ("m", "N"), ("touch", "n"), ("fn", "n")))
(OUT_UP, OUT_NVALVE, OUT_DIRCHG, OUT_QE_PHI, OUT_QE_M, OUT_PL, OUT_OK) = (
    OUTPUTS.coef(b)[2] for b, _ in OUTPUTS.blocks[:7])
OUT_M, OUT_TOUCH, OUT_FN = (OUTPUTS.coef(b) for b in ("m", "touch", "fn"))
# out[OUT_OK]: 1.0, or the code of the first check the sample failed
FAIL_NONFINITE, FAIL_PRESSURE, FAIL_JOINT_SPEED, FAIL_OBJECT_SPEED, FAIL_PENETRATION = (
    -1.0, -2.0, -3.0, -4.0, -5.0)
FAILURES = {
    FAIL_NONFINITE: "the plant state became non-finite (the integrator diverged)",
    FAIL_PRESSURE: "a chamber pressure passed SimParams.pressure_bound (the integrator diverged)",
    FAIL_JOINT_SPEED: "a joint speed passed SimParams.joint_speed_bound (the integrator diverged)",
    FAIL_OBJECT_SPEED: "the object speed passed SimParams.object_speed_bound (the integrator "
                       "diverged)",
    FAIL_PENETRATION: "a finger pad passed SimParams.penetration_bound of the object's radius "
                      "(the object is crushed, past the contact model)",
}


# rows of `cw` past the controller's (controller.CW_*): the sensor readings of measure_step
CW_PHIM, CW_PAM, CW_TOUCH = range(NCW_CONTROL, NCW_CONTROL + 3)
NCW = NCW_CONTROL + 3


class Detector(NamedTuple):
    """The contact detection's tables: its own actuator model (plant.layout J_* columns, with
    the model error), each joint's finger, and whether the true contacts replace its flags."""

    Jd: np.ndarray
    finger_of: np.ndarray
    ideal: bool


class Reference(NamedTuple):
    """This sample's references w_s = (phi_s, M_s) of every joint."""

    phi_s: np.ndarray
    m_s: np.ndarray


class Noise(NamedTuple):
    """This sample's sensor noise, drawn by the caller from the env's RNG: angles (rad) and
    chamber pressures (Pa), one per joint."""

    phi: np.ndarray
    p: np.ndarray


def out_size(n_joints: int, n_fingers: int) -> int:
    return OUTPUTS.size(n_joints, n_fingers)


class Workspace:
    """Preallocated arrays for `closed_loop_sample` (one per env; never shared)."""

    def __init__(self, n_joints: int, n_fingers: int, first: np.ndarray, state_size: int):
        self.sc, self.aux, self.stages = make_work(n_joints, first, state_size)
        self.cw = np.zeros((NCW, n_joints))
        self.uv_new = np.zeros(n_joints)
        self.out = np.zeros(out_size(n_joints, n_fingers))


def new_control_state(n_joints: int, n_fingers: int, phi0: np.ndarray) -> np.ndarray:
    cs = np.zeros(CONTROL.size(n_joints, n_fingers))
    CONTROL.views(cs, n_joints, n_fingers)["phim"][:] = phi0
    return cs


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def measure_step(x, cs, plant, det, ref, noise, up, uv_new, cw, work, out):
    """After the plant (bundles.Plant) has been integrated over the sample with the pump
    command `up` and the valve commands `uv_new` (work.sc and work.aux hold its final outputs;
    `remember_valves` has made uv_new the controller's previous commands): the sensors with
    their `noise` (Noise), the detection (`det`, Detector: the detector's own model) and the
    per-sample metric terms against the references `ref` (Reference) into `out`."""
    J, S, O, first = plant.J, plant.S, plant.O, plant.first
    phi_s, m_s = ref
    sc, aux = work.sc, work.aux
    N = phi_s.shape[0]
    nf = first.shape[0] - 1
    nv = 0.0
    for q in range(N):
        nv += 1.0 if uv_new[q] > 0.0 else 0.0  # a valve sample, whatever its duty
    up_prev = cs[at(CS_UP, N, 0)]
    cs[at(CS_UP, N, 0)] = up
    cs[at(CS_PLM, N, 0)] = aux[A_PL]
    # sensors: angles and chamber pressures, plus the caller's noise draws
    phim = cw[CW_PHIM]
    pam = cw[CW_PAM]
    touch = cw[CW_TOUCH]
    for q in range(N):
        phim[q] = x[q] + noise.phi[q]
        pam[q] = sc[SC_PA, q] + noise.p[q]
    for f in range(nf):
        touch[f] = 1.0 if sc[SC_FN, f] > 0.0 else 0.0
    detect(cs, det.Jd, S, det.finger_of, phim, pam, m_s, det.ideal, touch[:nf])
    # per-sample metric terms (eqs. 18-22) against the true plant outputs
    qphi = 0.0
    qm = 0.0
    guard = S[S_QE_GUARD]
    ok = 1.0
    for q in range(N):
        mq = -sc[SC_TAUC, q]  # torque the joint exerts on the object
        out[at(OUT_M, N, 0) + q] = mq
        dphi = (phi_s[q] - x[q]) / max(abs(phi_s[q]), guard)
        dm = (m_s[q] - mq) * J[q, J_KR]
        qphi += dphi * dphi
        qm += dm * dm
    # physical bounds (SimParams), the first one passed gives the failure code (FAIL_*); every
    # test is written so that a NaN fails it
    pb = S[S_PBOUND]
    wb = S[S_WBOUND]
    for q in range(N):
        if ok > 0.0 and not abs(sc[SC_PA, q]) <= pb:
            ok = FAIL_PRESSURE
        if ok > 0.0 and not abs(x[at(X_OMEGA, N, 0) + q]) <= wb:
            ok = FAIL_JOINT_SPEED
    vb = S[S_VBOUND]
    ovx, ovy = x[at(X_OVX, N, 0)], x[at(X_OVY, N, 0)]
    if ok > 0.0 and not ovx * ovx + ovy * ovy <= vb * vb:
        ok = FAIL_OBJECT_SPEED
    if ok > 0.0 and not aux[A_DMAX] <= S[S_DBOUND] * O[O_R]:
        ok = FAIL_PENETRATION
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            ok = FAIL_NONFINITE
    for f in range(nf):
        out[at(OUT_TOUCH, N, 0) + f] = touch[f]
        out[at(OUT_FN, N, nf) + f] = sc[SC_FN, f]
    out[OUT_UP] = up
    out[OUT_NVALVE] = nv
    out[OUT_DIRCHG] = 0.5 * abs(sign(up) - sign(up_prev))
    out[OUT_QE_PHI] = qphi
    out[OUT_QE_M] = qm
    out[OUT_PL] = aux[A_PL]
    for i in range(out.shape[0]):  # OUT_OK still holds the last sample's code: finite
        if not math.isfinite(out[i]):
            ok = FAIL_NONFINITE
    out[OUT_OK] = ok  # 1: the state and every output finite and within the bounds


def substep_factor(J, S, O, ncl) -> int:
    """The least integer f >= 1 such that the sample's longest RK4 steps, those of ncl * f
    steps clear of the stops, keep h * lambda within S_HLAMBDA for the contact's fastest rate
    lambda = c/m + sqrt(k/m) (docs/model.md, section 5): k, c the stiffer of the object's
    radial and the pad's tangential spring and damper, m a link's tip-equivalent mass
    (m_link / 3 about its joint) or the object's, which two contacts hold (2k, 2c). The object
    changes from episode to episode, so its step adapts (the env computes f once per object into
    O[O_SUBSTEPS]); the gripper's own modes are the user's `SimParams.substeps`. f = 1 for the
    paper's objects and the random ranges."""
    k = max(O[O_K], S[S_KT])
    c = max(O[O_C], S[S_CT])
    mo = O[O_M]
    lam = 2.0 * c / mo + math.sqrt(2.0 * k / mo)
    for q in range(J.shape[0]):
        m = J[q, J_MASS] / 3.0
        lam = max(lam, c / m + math.sqrt(k / m))
    return max(1, int(math.ceil(S[S_TA] * lam / (S[S_HLAMBDA] * ncl))))


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def remember_valves(cs, uv_new):
    """The sample's valve commands become the previous ones in the controller's state: the next
    sample's valve ramps start from them, its keep-open hysteresis and the detection's blanking
    of open valves read them."""
    N = uv_new.shape[0]
    for q in range(N):
        cs[at(CS_VALVE, N, 0) + q] = uv_new[q]


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def held(uv_prev, uv_new):
    for q in range(uv_new.shape[0]):
        if uv_prev[q] != uv_new[q]:
            return False
    return True


# inlined into closed_loop_sample, so that the split adds no call to the sample
@njit(cache=True, error_model="numpy", inline="always", **NO_RUNTIME)
def advance_plant(x, plant, u, work):
    """The plant (bundles.Plant) over one sample with the inputs `u` (bundles.Held) held, in
    place: a rest kept, else the longer steps clear of the stops, else (or where a joint reached
    a stop on the way) the steps for the stops (SimParams). Returns the right-hand-side
    evaluations it took (1 for the rest test, 4 per RK4 step and 1 at the end of each
    integration): what a sample costs (scripts/profile_step.py)."""
    J, S, O, first = plant.J, plant.S, plant.O, plant.first
    N = first[first.shape[0] - 1]
    stages = work.stages
    f = int(O[O_SUBSTEPS])  # substep_factor, computed once per object
    ncl = int(S[S_NCLEAR]) * f
    nsub = int(S[S_NSUB]) * f
    ta = S[S_TA]
    done = False
    evals = 0
    frac = S[S_REST]
    if frac > 0.0 and rest_candidate(x, N, ta, frac) and held(u.uv_prev, u.uv_now):
        # the valve commands held (no ramp), so the plant is autonomous over the sample: if the
        # rates at x move no state by more than frac of its tolerance, x is a rest and stays
        # (the gripper waiting for its plan, an object held with the valves closed); one
        # evaluation instead of 93-129 (SimParams.rest_fraction)
        io_pl = at(X_PLINE, N, 0)
        p_start = x[io_pl]
        integrate_sample(x, plant, u, ta, 0, work)
        evals += 1
        done = at_rest(stages[0], N, ta, frac)
        if not done:
            x[io_pl] = p_start  # Newton's start as it was: the sample is integrated as without
    if not done and ncl < nsub and stop_clearance(x, J, N) >= S[S_STOPMARGIN]:
        # clear of the stops, the stiffest mode is the slower one: try the longer step, and keep
        # it unless a joint reached a stop on the way (then the sample is redone)
        backup = stages[5]
        # element loops, not slice assignment: numba compiles the latter's shape-error message
        # formatting, which costs seconds of cold start
        for i in range(x.shape[0]):
            backup[i] = x[i]
        done = integrate_sample(x, plant, u, ta, ncl, work) >= 0.0
        evals += 4 * ncl + 1
        if not done:
            for i in range(x.shape[0]):
                x[i] = backup[i]
    if not done:
        integrate_sample(x, plant, u, ta, nsub, work)
        evals += 4 * nsub + 1
    return evals


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def closed_loop_sample(x, cs, plant, det, ref, noise, uv_new, cw, work, out):
    """One sample: the controller's commands from cs and the references `ref` (Reference)
    into uv_new (and its scratch cw), the plant (bundles.Plant) integrated over the sample with
    them held (`advance_plant`, its scratch `work`, bundles.Scratch), then `measure_step` into
    cs and out."""
    N = ref.phi_s.shape[0]
    up = control(cs, plant.J, plant.S, det.finger_of, ref.phi_s, ref.m_s, uv_new, cw)
    uv_prev = cs[at(CS_VALVE, N, 0):at(CS_VALVE, N, 0) + N]
    advance_plant(x, plant, Held(up, uv_prev, uv_new), work)
    remember_valves(cs, uv_new)
    measure_step(x, cs, plant, det, ref, noise, up, uv_new, cw, work, out)
