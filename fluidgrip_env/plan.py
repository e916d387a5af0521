"""The superior level's plan: ramp-shaped references w_r = (phi_r, M_r) for all samples.

The closing path is the same for every finger (joint angles in the ratio `PlanParams.coupling`);
its amplitude is computed from the planned object so that the planned contact happens at the
closing fraction `x_contact` (paper Fig. 3: the plan closes beyond the planned contact).
The planned grasp torques are the planned normal force `grasp_force` times each joint's lever at
the planned contact. Key times (paper eqs. 1-2): k_PC, the first sample with M_r > 0; k_PDE, the
first sample with phi_r[k] < phi_r[k-1].
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.plant.kinematics import finger_clearance


@dataclass(frozen=True)
class Plan:
    t: np.ndarray          # (k_max,) sample times, s
    phi: np.ndarray        # (k_max, N) planned joint angles phi_r, rad
    torque: np.ndarray     # (k_max, N) planned joint torques M_r, N m
    k_pc: np.ndarray       # (N,) planned contact samples
    k_pde: np.ndarray      # (N,) predicted disengagement samples
    phi_contact: np.ndarray  # (N,) planned contact angles
    grasp_torque: np.ndarray  # (N,) planned grasp torques M_grasp, N m

    @property
    def k_max(self) -> int:
        return int(self.t.shape[0])


def closing_fraction(pp, t: np.ndarray) -> np.ndarray:
    tp = [0.0, pp.t_close, pp.t_fast_end, pp.t_closed, pp.t_open, pp.t_opened, pp.duration]
    xp = [0.0, 0.0, pp.x_fast, 1.0, 1.0, 0.0, 0.0]
    return np.interp(t, tp, xp)


def planned_contact_time(pp) -> float:
    """Time at which the closing fraction reaches x_contact (on the slow closing segment)."""
    return pp.t_fast_end + (pp.x_contact - pp.x_fast) / (1.0 - pp.x_fast) * (
        pp.t_closed - pp.t_fast_end)


def contact_angles(p: GripperParams, obj: ObjectParams, resolution: int = 4000,
                   stride: int = 64) -> np.ndarray:
    """Joint angles along the coupled closing path at which each finger first touches `obj`.

    The first point of a `resolution`-point grid with no clearance left: found on every
    `stride`-th point first, then point by point after the last clear one: the same point as a
    full scan unless a contact window narrower than `stride` points (1.4 deg) opened and closed
    again before it (tested equal for the planned object and Table II); ~130 instead of up to
    4000 clearance evaluations, which made gym.make in a fresh process 0.3 s faster."""
    out = np.zeros(p.n_joints)
    q = 0
    for i, f in enumerate(p.fingers):
        m = len(f.joints)
        direction = np.asarray(p.plan.coupling[:m], dtype=float)
        smax = min(jp.stroke for jp in f.joints) / direction.max()
        grid = np.linspace(0.0, smax, resolution)

        def touches(j, q=q, m=m, i=i, direction=direction, grid=grid):
            phi = np.zeros(p.n_joints)
            phi[q:q + m] = grid[j] * direction
            return finger_clearance(p, phi, obj.position, obj.radius)[i] <= 0.0

        found = None
        coarse = next((j for j in range(0, resolution, stride) if touches(j)), None)
        last = resolution - 1
        if coarse is None and touches(last):
            coarse = last
        if coarse is not None:
            j0 = max(coarse - stride + 1, 0)
            found = grid[next(j for j in range(j0, coarse + 1) if touches(j))]
        if found is None:
            raise ValueError(f"the planned object (radius {obj.radius} m at {obj.position} m) "
                             f"is out of reach of finger {f.name!r}: no plan can be made")
        out[q:q + m] = found * direction
        q += m
    return out


def contact_levers(p: GripperParams, obj: ObjectParams, phi: np.ndarray) -> np.ndarray:
    """Per joint: torque per newton of normal force at each finger's contact with `obj` (m).

    The finger exerts -J^T n per unit force, n the unit normal from the object centre towards
    the finger at its closest link point; J is the Jacobian of that point fixed on its link.
    """
    from fluidgrip_env.plant.kinematics import finger_points

    out = np.zeros(p.n_joints)
    c = np.asarray(obj.position, dtype=float)
    q0 = 0
    for i, f in enumerate(p.fingers):
        m = len(f.joints)
        pts = finger_points(p, phi)[i]
        best = None
        for link in range(m):
            a, b = pts[link], pts[link + 1]
            d = b - a
            t = float(np.clip(np.dot(c - a, d) / np.dot(d, d), 0.0, 1.0))
            qpt = a + t * d
            dist = float(np.linalg.norm(qpt - c))
            if best is None or dist < best[0]:
                best = (dist, link, t, qpt)
        _, link, t, qpt = best
        n = (qpt - c) / np.linalg.norm(qpt - c)
        eps = 1e-7
        for j in range(m):
            if j > link:
                continue
            dphi = np.array(phi, dtype=float)
            dphi[q0 + j] += eps
            pts2 = finger_points(p, dphi)[i]
            moved = pts2[link] + t * (pts2[link + 1] - pts2[link])
            out[q0 + j] = -float(np.dot((moved - qpt) / eps, n))
        q0 += m
    return out


@lru_cache(maxsize=64)
def make_plan(p: GripperParams, planned: ObjectParams) -> Plan:
    """The plan for hand `p` and planned object `planned` (cached: both are frozen; the arrays
    of the returned plan are read-only)."""
    plan = _make_plan(p, planned)
    for a in (plan.t, plan.phi, plan.torque, plan.k_pc, plan.k_pde, plan.phi_contact,
              plan.grasp_torque):
        a.setflags(write=False)
    return plan


def _make_plan(p: GripperParams, planned: ObjectParams) -> Plan:
    pp = p.plan
    k_max = int(round(pp.duration / p.sim.sample_time))
    t = np.arange(k_max) * p.sim.sample_time
    phi_c = contact_angles(p, planned)
    x = closing_fraction(pp, t)
    phi = x[:, None] * (phi_c / pp.x_contact)[None, :]
    t_pc = planned_contact_time(pp)
    t_up = t_pc + pp.torque_rise
    t_down = pp.t_torque_off + pp.torque_fall
    if not t_up < pp.t_torque_off:
        raise ValueError("PlanParams.torque_rise must end before t_torque_off")
    shape = np.interp(t, [0.0, t_pc, t_up, pp.t_torque_off, t_down, pp.duration],
                      [0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
    # grasp torques consistent with the planned contact: the planned normal force times each
    # joint's lever, so the planned torques hold the planned object without rolling it
    grasp = pp.grasp_force * contact_levers(p, planned, phi_c)
    if np.any(grasp <= 0.0):
        raise ValueError("the planned contact gives a joint no lever to press the object with; "
                         f"levers {grasp / pp.grasp_force} m")
    torque = shape[:, None] * grasp[None, :]
    k_pc = np.array([int(np.argmax(torque[:, q] > 0.0)) for q in range(p.n_joints)])
    dec = np.diff(phi, axis=0) < 0.0
    k_pde = np.array([int(np.argmax(dec[:, q])) + 1 for q in range(p.n_joints)])
    return Plan(t, phi, torque, k_pc, k_pde, phi_c, grasp)
