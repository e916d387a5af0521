"""Physics invariants of the plant: fluid, energy, contact forces, stick-slip."""

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.layout import STATE
from fluidgrip_env.params import (
    DISTAL,
    ContactParams,
    FingerParams,
    GripperParams,
    JointParams,
    ObjectParams,
    SimParams,
)
from fluidgrip_env.plan import make_plan
from fluidgrip_env.plant import dynamics as D
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.bundles import Held, Plant, Scratch
from fluidgrip_env.plant.dynamics import (
    A_FOX,
    A_FOY,
    A_PL,
    SC_TAUC,
    displacement,
    finger_accelerations,
    geometric_volume,
    return_torque,
    rhs,
    two_link_accelerations,
)
from fluidgrip_env.plant.integrator import integrate_sample, make_work
from fluidgrip_env.plant.kinematics import finger_points
from fluidgrip_env.plant.packing import object_array, pack
from fluidgrip_env.plant.state import initial_state
from fluidgrip_env.scenarios import PLANNED_OBJECT


def test_fluid_is_conserved_with_the_pump_accounted_for():
    """Chambers gain exactly what the pump delivered (random references stress every valve)."""
    env = FluidGripEnv(scenario=3)
    env.reset(seed=0)
    o = STATE.offsets(env.N)
    v0 = env.get_state()["x"][o["volume"]:o["volume"] + env.N].sum()
    rng = np.random.default_rng(4)
    for _ in range(70):
        env.step(rng.uniform(-1, 1, 8).astype(np.float32))
        gained = env.get_state()["x"][o["volume"]:o["volume"] + env.N].sum() - v0
        # the valve flows are Newton's last linearisation, which sums to the pump's flow at the
        # line pressure it returns: what remains is rounding, ~1e-16 of ~1e-6 m^3/s flows over
        # 3.5 s (10^4 fuzz episodes: worst 2.5e-20 m^3); bound: 1e-7 of a stroke
        assert abs(gained - env.get_state()["x"][o["pumped"]]) < 1e-14


def test_line_pressure_and_valve_flows_are_the_flow_balance_to_newtons_bound():
    """rhs solves Q_max nu - G_P p_L = sum_q s_q K_v g(p_L - p_A,q) for p_L and takes the valve
    flows from Newton's last linearisation: compared with an exact root (brentq) of the same
    balance and the orifice law evaluated there, on random chamber pressures, openings and pump
    speeds."""
    from scipy.optimize import brentq

    p = GripperParams()
    P = pack(p, np.full(4, 0.05))
    N = p.n_joints
    h = p.hydraulics
    x = initial_state(p, ObjectParams(radius=0.01, position=(0.0, 0.3)))
    O = object_array(ObjectParams(radius=0.01, position=(0.0, 0.3)))
    sc, aux, _ = make_work(N, P.first, x.size)
    dx = np.zeros_like(x)
    io = 4 * N
    rng = np.random.default_rng(7)

    def g(d):
        return d / (d * d + h.p_cr ** 2) ** 0.25

    checked = 0
    for _ in range(300):
        pa = rng.uniform(0.0, 4e5, N)
        u = (rng.random(N) < 0.6).astype(float)
        if not u.any():
            continue
        x[:N] = rng.uniform(0.0, 1.2, N)
        for q in range(N):
            x[2 * N + q] = geometric_volume(P.joint, q, x[q]) + pa[q] * P.joint[q, L.J_CA]
        x[io] = rng.uniform(-1.0, 1.0)
        x[io + 7] = rng.uniform(-1e5, 5e5)  # Newton's start, anywhere
        # t_rel past the valve ramp: the openings are the commands
        rhs(0.01, x, dx, Plant(P.joint, P.finger, P.scalar, O, P.first), Held(0.0, u, u), sc, aux)
        pl = aux[A_PL]
        if pl <= h.p_min:
            continue  # cavitation: the pump delivers what the valves pass, by definition
        def balance(pp, nu=x[io], u=u, pa=pa):
            return h.pump_flow * nu - h.pump_slip * pp - np.sum(u * h.valve_conductance
                                                                * g(pp - pa))

        root = brentq(balance, -1e7, 1e7, xtol=1e-9, rtol=1e-15)
        # Newton stops on a step d < 10 Pa; its error is then <= |g''/2g'| d^2 <= 0.31/p_cr d^2
        # = 6.2e-3 Pa at p_cr = 5 kPa (dynamics.solve_flow)
        assert abs(pl - root) < 6.2e-3
        flows = dx[2 * N:3 * N]
        exact = u * h.valve_conductance * g(pl - pa)
        # linearised over that last step: error <= |g''|/2 K_v d^2 <= 0.31/p_cr K_v/sqrt(p_cr)
        # d^2 = 4.6e-13 m^3/s (against flows of ~1e-6 m^3/s)
        assert np.all(np.abs(flows - exact) < 4.6e-13)
        # and they sum to the pump's delivery at p_L: rounding of ~1e-6 m^3/s terms only
        assert abs(flows.sum() - dx[io + 5]) < 1e-20
        checked += 1
    assert checked > 100


def test_actuator_torque_is_the_virtual_work_of_the_chamber():
    """a(phi) = dV_g/dphi, so p * a * omega = p * dV_g/dt: no energy is created."""
    p = GripperParams()
    P = pack(p, np.full(4, 0.05))
    for q in range(4):
        for phi in np.linspace(0.0, 1.5, 7):
            h = 1e-6
            fd = (geometric_volume(P.joint, q, phi + h) - geometric_volume(P.joint, q, phi - h)) \
                / (2 * h)
            assert displacement(P.joint, q, phi) == pytest.approx(fd, rel=1e-8)


def _undamped_params():
    j1 = replace(JointParams(), damping=1e-12)
    j2 = replace(DISTAL, damping=1e-12)
    fingers = (FingerParams("thumb", (-0.03, 0.0), -1, joints=(j1, j2)),
               FingerParams("forefinger", (0.03, 0.0), 1, joints=(j1, j2)))
    return GripperParams(fingers=fingers, contact=replace(ContactParams(), stop_damping=1e-12),
                         sim=SimParams(substeps=500))


def _energy(p, P, x):
    """Kinetic + chamber + elastic-return + stop energy of the fingers (valves closed)."""
    N = p.n_joints
    phi, om = x[:N], x[N:2 * N]
    e = 0.0
    for q, jp in enumerate(p.joints()):
        pa = (x[2 * N + q] - geometric_volume(P.joint, q, phi[q])) / jp.compliance
        e += 0.5 * jp.compliance * pa ** 2
        e += jp.return_torque * phi[q] + 0.5 * jp.return_stiffness * phi[q] ** 2
        if phi[q] < 0:
            e += 0.5 * p.contact.stop_stiffness * phi[q] ** 2
    # kinetic: COM velocities by finite differences of the kinematics along omega
    h = 1e-7
    pts0 = finger_points(p, phi)
    pts1 = finger_points(p, phi + h * om)
    q = 0
    for f, a, b in zip(p.fingers, pts0, pts1, strict=True):
        th = np.cumsum(om[q:q + len(f.joints)])
        for j, jp in enumerate(f.joints):
            c0 = 0.5 * (a[j] + a[j + 1])
            c1 = 0.5 * (b[j] + b[j + 1])
            v = (c1 - c0) / h
            inertia = jp.link_mass * jp.link_length ** 2 / 12
            e += 0.5 * jp.link_mass * v @ v + 0.5 * inertia * th[j] ** 2
        q += len(f.joints)
    return e


def test_closed_chambers_without_damping_conserve_energy():
    p = _undamped_params()
    P = pack(p, np.full(4, 0.05))
    far = ObjectParams(radius=0.01, position=(0.0, 0.3))  # nothing to touch
    O = object_array(far)
    x = initial_state(p, far)
    N = p.n_joints
    x[2 * N:3 * N] += 3e-8  # pressurise the closed chambers: the fingers swing and oscillate
    sc, aux, st = make_work(N, P.first, x.size)
    closed = np.zeros(N)
    e0 = _energy(p, P, x)
    energies = []
    for _ in range(10):
        integrate_sample(x, Plant(P.joint, P.finger, P.scalar, O, P.first),
                         Held(0.0, closed, closed), 0.05, 500, Scratch(sc, aux, st))
        energies.append(_energy(p, P, x))
    energies = np.array(energies)
    assert np.abs(x[N:2 * N]).max() > 0.05  # it really moved
    # the model conserves energy exactly (virtual work, test above); what remains is RK4's
    # truncation error at omega*h ~ 0.1: ~1e-7 per step, < 1e-3 over these 5000 steps
    assert np.all(np.abs(energies / e0 - 1.0) < 1e-3)


def _contact_setup(overlap):
    """Forefinger at its planned contact angles, object moved `overlap` into its distal link."""
    p = GripperParams()
    plan = make_plan(p, PLANNED_OBJECT)
    P = pack(p, plan.grasp_torque)
    x = initial_state(p, PLANNED_OBJECT)
    N = p.n_joints
    x[:N] = plan.phi_contact
    pts = finger_points(p, x[:N])[1]
    c = np.array(PLANNED_OBJECT.position)
    a, b = pts[1], pts[2]
    t = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0, 1)
    qpt = a + t * (b - a)
    n = (qpt - c) / np.linalg.norm(qpt - c)
    gap = np.linalg.norm(qpt - c) - PLANNED_OBJECT.radius - p.contact.pad_radius
    shift = (gap + overlap) * n
    o = STATE.offsets(N)
    x[o["ox"]] += shift[0]
    x[o["oy"]] += shift[1]
    x[:2] = 0.0  # thumb open, far from the object
    return p, P, x, n


@pytest.mark.parametrize("overlap", [-1e-4, 2e-4])
def test_contact_force_points_from_object_to_finger_and_vanishes_without_overlap(overlap):
    p, P, x, n = _contact_setup(overlap)
    O = object_array(PLANNED_OBJECT)
    sc, aux, _ = make_work(p.n_joints, P.first, x.size)
    dx = np.zeros_like(x)
    rhs(0.0, x, dx, Plant(P.joint, P.finger, P.scalar, O, P.first),
        Held(0.0, np.zeros(4), np.zeros(4)), sc, aux)
    f_obj = np.array([aux[A_FOX], aux[A_FOY]])
    if overlap < 0:
        assert np.all(f_obj == 0.0) and np.all(sc[SC_TAUC, :4] == 0.0)
    else:
        # force on the object is along -n (from finger to object), on the finger along +n
        assert f_obj @ (-n) == pytest.approx(PLANNED_OBJECT.stiffness * overlap, rel=1e-6)
        # the finger is pushed open: negative generalised force on both forefinger joints
        assert np.all(sc[SC_TAUC, 2:4] < 0.0)


@pytest.mark.parametrize("overlap,moves", [(2e-4, False), (6e-4, True)])
def test_stuck_object_stays_put_under_sub_static_load(overlap, moves):
    """k_r * overlap = 0.2 N < mu_s m g = 0.39 N: stuck; 0.6 N: it slides. The finger is made
    immovable (link masses x 1e9) so the load stays constant over the sample."""
    p, P, x, n = _contact_setup(overlap)
    P.joint[:, L.J_MASS] *= 1e9
    P.joint[:, L.J_INERTIA] *= 1e9
    O = object_array(PLANNED_OBJECT)
    sc, aux, st = make_work(p.n_joints, P.first, x.size)
    o = STATE.offsets(p.n_joints)
    start = x[[o["ox"], o["oy"]]].copy()
    closed = np.zeros(4)
    for _ in range(4):
        integrate_sample(x, Plant(P.joint, P.finger, P.scalar, O, P.first),
                         Held(0.0, closed, closed), 0.05, 50, Scratch(sc, aux, st))
    moved = np.linalg.norm(x[[o["ox"], o["oy"]]] - start)
    if moves:
        assert moved > 1e-4
    else:
        # Karnopp holds it exactly: no creep at all
        assert moved < 1e-12


def test_friction_has_no_jump_where_the_object_breaks_loose():
    """Just above the static limit (load mu_s m g (1 + 1e-4)) the object at rest accelerates by
    ~(load - mu_s m g)/m, not by (mu_s - mu_k) g = 0.98 m/s^2 as with a sudden drop to mu_k:
    the force is continuous across break-away (the integrator's order depends on it)."""
    o = STATE.offsets(4)
    w = PLANNED_OBJECT.mass * ContactParams().gravity
    limit = PLANNED_OBJECT.static_friction * w / PLANNED_OBJECT.stiffness  # overlap at mu_s m g
    acc = {}
    for f in (1.0 - 1e-4, 1.0 + 1e-4):
        p, P, x, n = _contact_setup(limit * f)
        O = object_array(PLANNED_OBJECT)
        sc, aux, _ = make_work(p.n_joints, P.first, x.size)
        dx = np.zeros_like(x)
        rhs(0.0, x, dx, Plant(P.joint, P.finger, P.scalar, O, P.first),
            Held(0.0, np.zeros(4), np.zeros(4)), sc, aux)
        acc[f] = np.hypot(dx[o["ox"] + 2], dx[o["oy"] + 2])
    assert acc[1.0 - 1e-4] == 0.0  # stuck
    # above: 1e-4 of the static load over the mass, ~4e-4 m/s^2; bound 10x that, 1e-3 of the jump
    assert 0.0 < acc[1.0 + 1e-4] < 10 * 1e-4 * PLANNED_OBJECT.static_friction * 9.81


def test_rk4_keeps_fourth_order_over_a_sample_in_which_valves_open():
    """The valve ramps end inside the sample (3 ms); the steps are placed so that one ends there.
    Then halving the step cuts the error ~10-16x; with uniform steps the ramp's kink falls inside
    a step and the same halving (80 -> 160 steps) cuts it only 3.2-3.9x (measured)."""
    p = GripperParams()
    P = pack(p, np.full(4, 0.05))
    far = ObjectParams(radius=0.01, position=(0.0, 0.3))  # no contact, no table friction
    O = object_array(far)
    N = p.n_joints
    o = STATE.offsets(N)
    x0 = initial_state(p, far)
    phi = np.radians([30.0, 20.0, 30.0, 20.0])  # mid-range, at rest: no stop is touched
    x0[:N] = phi
    for q in range(N):  # chamber pressure balancing the elastic return
        pa = return_torque(P.joint, q, phi[q]) / displacement(P.joint, q, phi[q])
        x0[o["volume"] + q] = geometric_volume(P.joint, q, phi[q]) + P.joint[q, L.J_CA] * pa
    sc, aux, st = make_work(N, P.first, x0.size)

    def run(nsub, up):
        x = x0.copy()
        integrate_sample(x, Plant(P.joint, P.finger, P.scalar, O, P.first),
                         Held(up, np.zeros(N), np.ones(N)), 0.05, nsub, Scratch(sc, aux, st))
        return x[:N]

    for up in (0.6, 0.3, -0.6):
        ref = run(4096, up)
        e80, e160 = np.abs(run(80, up) - ref).max(), np.abs(run(160, up) - ref).max()
        assert e160 > 1e-11  # above round-off, so the ratio means something
        assert e80 / e160 > 8.0


def test_two_link_fingers_written_out_are_the_generic_mass_matrix_solve():
    """rhs takes `two_link_accelerations` for two-link fingers (the default gripper's) instead of
    the generic `finger_accelerations`. Same operations; only FMA fusion and vectorisation may
    round differently: a few ulps, times the mass matrix's condition number (~30), so agreement
    to 1e-12 relative; a wrong or missing term would be off by far more."""
    env = FluidGripEnv(scenario="random")
    P, N = env.packed, env.N
    rng = np.random.default_rng(3)
    checked = 0
    for ep in range(4):
        env.reset(seed=ep)
        for _ in range(env.k_max):
            x = env.get_state()["x"].copy()
            x[N:2 * N] += rng.normal(0.0, 3.0, N)  # fast joints: the centripetal bias matters
            sc, aux, _ = make_work(N, P.first, x.size)
            uv = rng.integers(-1, 2, N).astype(float)
            rhs(0.01, x, np.zeros_like(x),
                Plant(P.joint, P.finger, P.scalar, env.sim.O, P.first), Held(0.5, uv, uv),
                sc, aux)
            for f in range(P.first.size - 1):
                q0 = P.first[f]
                assert P.first[f + 1] - q0 == 2
                want, got = np.zeros_like(x), np.zeros_like(x)
                finger_accelerations(x, want, P.joint, sc.copy(), N, q0, 2)
                two_link_accelerations(x, got, P.joint, sc.copy(), N, q0)
                acc = slice(N + q0, N + q0 + 2)
                scale = np.abs(want[acc]).max()
                assert np.abs(got[acc] - want[acc]).max() <= 1e-12 * scale
                # the angle rates are copied, and nothing else is written
                assert np.array_equal(got[q0:q0 + 2], x[N + q0:N + q0 + 2])
                got[acc], got[q0:q0 + 2] = 0.0, 0.0
                assert not got.any()
                checked += 1
            env.step(rng.uniform(-1, 1, env.action_space.shape))
    assert checked == 4 * env.k_max * 2


@pytest.mark.parametrize("d", [-0.25, -0.07, 1e-5, 0.12, 0.2])
def test_stage_rotations_are_sincos_to_rounding(d):
    # every evaluation of a sample after its first rotates the anchors' sines and cosines
    # (addition theorem, series of sin d and cos d); d is added to every joint, so a distal link
    # turns by 2d, beyond ROTATE_MAX for the larger d, where sincos is called again and becomes
    # the anchor
    env = FluidGripEnv(scenario=1)
    env.reset(seed=0)
    P, N = env.packed, env.N
    sc, aux, _ = make_work(N, P.first, env.get_state()["x"].size)
    x0 = env.get_state()["x"].copy()
    x0[:N] = [0.3, 0.9, 0.5, 1.2]
    dx = np.zeros_like(x0)
    z = np.zeros(N)
    rhs(0.0, x0, dx, Plant(P.joint, P.finger, P.scalar, env.sim.O, P.first),
        Held(0.0, z, z), sc, aux)
    x = x0.copy()
    x[:N] += d
    rhs(0.0, x, dx, Plant(P.joint, P.finger, P.scalar, env.sim.O, P.first), Held(0.0, z, z),
        sc, aux, True)
    for f in range(env.n):
        q0, q1 = P.first[f], P.first[f + 1]
        th = -P.finger[f, L.F_SPLAY] + np.cumsum(x[q0:q1])
        sgn = P.finger[f, L.F_MIRROR]
        # a few ulps of values of magnitude <= 1: the series and the rotation round 3-4 times
        assert np.allclose(sc[D.SC_UX, q0:q1], -sgn * np.sin(th), rtol=0.0, atol=1e-15)
        assert np.allclose(sc[D.SC_UY, q0:q1], np.cos(th), rtol=0.0, atol=1e-15)
        assert np.allclose(sc[D.SC_DUY, q0:q1], -np.sin(th), rtol=0.0, atol=1e-15)
        far = np.abs(th - (-P.finger[f, L.F_SPLAY] + np.cumsum(x0[q0:q1]))) > D.ROTATE_MAX
        assert far.any() == (abs(2 * d) > D.ROTATE_MAX)
        # re-anchored there (th as rhs sums it, so to rounding of the sum's order)
        assert np.allclose(sc[D.SC_TH0, q0:q1][far], th[far], rtol=0.0, atol=1e-15)
        assert np.allclose(sc[D.SC_SN0, q0:q1][far], np.sin(th[far]), rtol=0.0, atol=1e-15)
        # elsewhere the first call's anchor stays (link k of the finger turned by (k + 1) d)
        th_first = th - d * np.arange(1, q1 - q0 + 1)
        assert np.allclose(sc[D.SC_TH0, q0:q1][~far], th_first[~far], rtol=0.0, atol=1e-15)


def test_a_sample_is_a_function_of_its_start_state_whatever_the_anchors_hold():
    # the rotations start from anchors in the scratch array, which the sample's first
    # evaluation sets from its start state: stale or inconsistent ones must change nothing
    env = FluidGripEnv(scenario=1)
    env.reset(seed=0)
    for a in np.linspace(-1.0, 1.0, 12)[:, None] * np.ones(env.action_space.shape):
        env.step(a)  # valves open, fingers moving
    P, N = env.packed, env.N
    x0 = env.get_state()["x"].copy()
    uv = np.ones(N)
    results = []
    for th0, sn0, cs0 in ((0.0, 0.0, 0.0), (0.1, 0.5, 0.5), (x0[0], np.sin(x0[0]), 2.0)):
        sc, aux, st = make_work(N, P.first, x0.size)
        sc[D.SC_TH0], sc[D.SC_SN0], sc[D.SC_CS0] = th0, sn0, cs0
        x = x0.copy()
        integrate_sample(x, Plant(P.joint, P.finger, P.scalar, env.sim.O, P.first),
                         Held(0.5, uv, uv), 0.05, 23, Scratch(sc, aux, st))
        results.append(x)
    assert np.abs(results[0][N:2 * N]).max() > 0.1  # the fingers turn: the anchors are used
    assert all(np.array_equal(results[0], r) for r in results[1:])


def test_every_caller_of_an_inlined_kernel_is_compiled_with_the_kernel_options():
    # numba compiles inlined code with the caller's options, so a caller without KERNEL's would
    # run rhs without FMA contraction and with Python's error model (as integrate_sample did up
    # to 0.7.0); the kernel modules are the ones whose sources key the compiled module
    import importlib

    from numba.core.registry import CPUDispatcher

    from fluidgrip_env.compiled.cache import KERNEL_SOURCES

    dispatchers = {}
    for src in KERNEL_SOURCES:
        mod = importlib.import_module("fluidgrip_env." + src[:-3].replace("/", "."))
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == mod.__name__:
                dispatchers[(mod.__name__, name)] = obj
    # by id: a module global named in a function may be unhashable; the inlined kernels are
    # those with KERNEL's float options (dynamics.INLINE), not integer helpers (layout.at)
    inline = {id(obj) for obj in dispatchers.values()
              if obj.targetoptions.get("inline") == "always" and "fastmath" in obj.targetoptions}
    assert id(D.rhs) in inline and id(D.solve_flow) in inline
    callers = []
    for (modname, name), obj in dispatchers.items():
        g = obj.py_func.__globals__
        if any(id(g.get(n)) in inline for n in obj.py_func.__code__.co_names):
            callers.append(name)
            opts = obj.targetoptions
            assert opts.get("fastmath") == D.KERNEL["fastmath"], (modname, name)
            assert opts.get("error_model") == "numpy", (modname, name)
    assert {"integrate_sample", "control", "rhs", "line_pressure"} <= set(callers)
