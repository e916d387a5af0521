"""The stop-aware step count: clear of the joint stops a sample takes clear_fraction * substeps
RK4 steps, and is integrated again with substeps when a joint reaches a stop on the way; a
sample at rest is kept, not integrated."""

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.params import GripperParams, SimParams
from fluidgrip_env.plant.bundles import Held, Plant, Scratch
from fluidgrip_env.plant.dynamics import rhs
from fluidgrip_env.plant.integrator import at_rest, rest_candidate
from fluidgrip_env.plant.packing import pack
from fluidgrip_env.simulation.sample import (
    Detector,
    Noise,
    Reference,
    Workspace,
    closed_loop_sample,
)

BASE = GripperParams()


def _sample(env: FluidGripEnv, x: np.ndarray, cs: np.ndarray, params: GripperParams):
    """One closed-loop sample from (x, cs) with the plant of `params`; returns the new x."""
    P = pack(params, env.plan.grasp_torque)
    ws = Workspace(env.N, env.n, P.first, x.size)
    x, cs = x.copy(), cs.copy()
    k = min(env.k, env.k_max - 1)
    closed_loop_sample(x, cs, Plant(P.joint, P.finger, P.scalar, env.sim.O, P.first),
                       Detector(env.sim.J_det, P.finger_of, False),
                       Reference(env.plan.phi[k].copy(), env.plan.torque[k].copy()),
                       Noise(np.zeros(env.N), np.zeros(env.N)), ws.uv_new, ws.cw,
                       Scratch(ws.sc, ws.aux, ws.stages), ws.out)
    return x


def _steps(n: int) -> GripperParams:
    """A plant that always integrates with n steps (the longer step turned off)."""
    return replace(BASE, sim=SimParams(substeps=n, clear_fraction=1.0))


@pytest.fixture
def env():
    e = FluidGripEnv(scenario=1)
    e.reset(seed=0)
    return e


def test_defaults_take_23_steps_clear_of_the_stops_and_32_on_them():
    assert (BASE.sim.substeps, BASE.sim.substeps_clear) == (32, 23)
    assert replace(BASE.sim, substeps=64).substeps_clear == 46  # halving the step halves both


def _run_until_clear(env, clearance):
    """Step the plan until every joint is more than `clearance` (rad) from its lower stop."""
    while env.k < env.k_max and env.get_state()["x"][:env.N].min() <= clearance:
        env.step(env.reference_to_action(env.plan.phi[env.k][env.part_joints],
                                         env.plan.torque[env.k][env.part_joints]))
    assert env.get_state()["x"][:env.N].min() > clearance


def test_a_sample_clear_of_the_stops_takes_the_longer_step(env):
    _run_until_clear(env, 3 * BASE.sim.stop_margin)
    x = _sample(env, env.get_state()["x"], env.get_state()["cs"], BASE)
    # bit for bit the 23-step integration, and measurably not the 32-step one
    x0, cs0 = env.get_state()["x"], env.get_state()["cs"]
    assert np.array_equal(x, _sample(env, x0, cs0, _steps(23)))
    assert not np.array_equal(x, _sample(env, x0, cs0, _steps(32)))


def test_a_sample_on_a_stop_takes_the_short_step(env):
    # at the start every finger rests on its open stop (phi0 < 0); a joint set moving there is
    # no rest
    assert env.get_state()["x"][:env.N].min() < 0.0
    x0 = env.get_state()["x"].copy()
    x0[env.N] = 0.05  # rad/s
    x = _sample(env, x0, env.get_state()["cs"], BASE)
    assert np.array_equal(x, _sample(env, x0, env.get_state()["cs"], _steps(32)))
    assert not np.array_equal(x, _sample(env, x0, env.get_state()["cs"], _steps(23)))


def test_the_start_is_a_rest_and_is_kept_not_integrated(env):
    x0 = env.get_state()["x"].copy()
    P = pack(BASE, env.plan.grasp_torque)
    dx = np.zeros_like(x0)
    z = np.zeros(env.N)
    st = env.core.state
    rhs(0.0, x0, dx, Plant(P.joint, P.finger, P.scalar, st.O, P.first), Held(0.0, z, z), st.sc,
        st.aux)
    # the stop spring balances the elastic return at zero gauge pressure: only rounding is
    # left (~1e-13 rad/s^2, against 93 rad/s^2 when phi0 = -tau0/k_stop left out k_E)
    assert np.abs(dx[:-1]).max() < 1e-9
    assert at_rest(dx, env.N, BASE.sim.sample_time, BASE.sim.rest_fraction)
    # the plan's first sample holds the valves closed: the state is kept bit for bit (the
    # line-pressure entry is Newton's start, not a state) ...
    kept = _sample(env, x0, env.get_state()["cs"], BASE)
    assert np.array_equal(kept[:-1], x0[:-1])
    # ... where integrating it moves it by rounding only
    moved = _sample(env, x0, env.get_state()["cs"], replace(BASE, sim=SimParams(rest_fraction=0.0)))
    assert not np.array_equal(moved[:-1], x0[:-1])
    assert np.allclose(moved[:-1], x0[:-1], rtol=0.0, atol=1e-12)


def test_keeping_rests_changes_a_run_by_rounding_only():
    import fluidgrip_env
    from fluidgrip_env.baselines.evaluate import evaluate

    base = fluidgrip_env.PARAMS[fluidgrip_env.LATEST]
    off = replace(base, sim=replace(base.sim, rest_fraction=0.0))
    runs = [evaluate(["petri-net", "no-coordination"], [5], env_kwargs=kw, keep_history=True)
            for kw in ({}, {"params": off})]
    for a, b in zip(*runs, strict=True):
        ha, hb = a["_history"], b["_history"]
        for key in ("contact", "true_contact", "phase"):
            assert np.array_equal(ha[key], hb[key]), key
        # the valve decisions; a pulse width modulated duty (v7) is computed from the
        # measured pressures, so it carries the same rounding
        assert np.array_equal(ha["u_v"] > 0.0, hb["u_v"] > 0.0)
        assert np.allclose(ha["u_v"], hb["u_v"], rtol=0.0, atol=1e-9)
        # the runs differ by the rounding of the kept samples' integration, which the 50
        # samples after them carry along: 4e-14 rad measured here, 5.3e-14 rad and a pump
        # command within 1.2e-13 over 800 random-object episodes
        assert np.allclose(ha["phi"], hb["phi"], rtol=0.0, atol=1e-10)
        assert np.allclose(ha["u_p"], hb["u_p"], rtol=0.0, atol=1e-10)
        assert a["q_e"] == pytest.approx(b["q_e"], rel=1e-10)


def test_a_joint_that_reaches_its_stop_on_the_way_is_integrated_again(env):
    x0 = env.get_state()["x"].copy()
    q = 1  # the thumb's distal joint: just clear of the margin, swinging back onto its stop
    x0[:env.N] = 2 * BASE.sim.stop_margin
    x0[q] = 1.2 * BASE.sim.stop_margin
    x0[env.N + q] = -5.0  # rad/s: reaches phi = 0 after ~12 ms of the 50 ms sample
    x = _sample(env, x0, env.get_state()["cs"], BASE)
    assert x[q] < 0.05 * BASE.sim.stop_margin  # it did reach the stop
    assert np.array_equal(x, _sample(env, x0, env.get_state()["cs"], _steps(32)))
    assert not np.array_equal(x, _sample(env, x0, env.get_state()["cs"], _steps(23)))


def test_the_stop_margin_is_where_the_longer_step_starts(env):
    _run_until_clear(env, 3 * BASE.sim.stop_margin)
    c = env.get_state()["x"][:env.N].min()
    inside = replace(BASE, sim=SimParams(stop_margin=1.01 * c))  # the state is inside it
    outside = replace(BASE, sim=SimParams(stop_margin=0.99 * c))
    x, cs = env.get_state()["x"], env.get_state()["cs"]
    assert np.array_equal(_sample(env, x, cs, inside), _sample(env, x, cs, _steps(32)))
    assert np.array_equal(_sample(env, x, cs, outside), _sample(env, x, cs, _steps(23)))


def test_the_valve_ramp_takes_two_steps_at_least_and_its_share_of_more():
    """One RK4 step across an opening valve broke the agreement with Radau (docs/model.md §5)."""
    from fluidgrip_env.plant.integrator import ramp_steps

    ta, tv = BASE.sim.sample_time, BASE.hydraulics.valve_time
    for nsub in range(3, 400):
        na = ramp_steps(ta, tv, nsub)
        assert 2 <= na <= nsub - 1
        # in proportion to the ramp's length once that asks for more than two
        assert na == max(2, round(nsub * tv / ta))
    assert ramp_steps(ta, tv, 2) == 1  # still one step on each side of the ramp's end


def test_a_nan_is_never_at_rest():
    N = 4
    dx = np.zeros(4 * N + 8)
    assert at_rest(dx, N, 0.05, 1e-3)
    for i in range(dx.size - 1):  # the last entry is the line pressure's, no rate
        d = dx.copy()
        d[i] = np.nan
        assert not at_rest(d, N, 0.05, 1e-3), i
    x = np.zeros(4 * N + 8)
    assert rest_candidate(x, N, 0.05, 1e-3)
    x[N] = np.nan
    assert not rest_candidate(x, N, 0.05, 1e-3)


def _advance(env, x0, cs):
    """advance_plant from (x0, cs) with the valves held as they are; returns its evaluations
    and the state it reached."""
    from fluidgrip_env.control.layout import CONTROL
    from fluidgrip_env.simulation.sample import advance_plant

    st, t = env.core.state, env.core.tables
    named = CONTROL.views(cs, env.N, st.flags.shape[1])
    uv = named["valve"].copy()
    x = x0.copy()
    work = Scratch(st.sc.copy(), st.aux.copy(), st.stages.copy())
    e = advance_plant(x, Plant(t.J, t.F, t.S, st.O, t.first),
                      Held(float(named["up"][0]), uv, uv.copy()), work)
    return e, x


def test_advance_plant_counts_the_evaluations_of_its_path(env):
    ncl, nsub = BASE.sim.substeps_clear, BASE.sim.substeps
    x0, cs = env.get_state()["x"].copy(), env.get_state()["cs"]
    # the start is a rest: one evaluation, the state kept
    e, x = _advance(env, x0, cs)
    assert e == 1 and np.array_equal(x[:-1], x0[:-1])
    # moving on a stop: the rest test is not tried (a joint speed), then the short steps
    x0[env.N] = 0.05  # rad/s
    assert _advance(env, x0, cs)[0] == 4 * nsub + 1
    # swinging back onto a stop from clear of the margin: the longer steps, then the
    # sample again with the short ones
    x0[:env.N] = 2 * BASE.sim.stop_margin
    x0[1] = 1.2 * BASE.sim.stop_margin
    x0[env.N + 1] = -5.0
    assert _advance(env, x0, cs)[0] == (4 * ncl + 1) + (4 * nsub + 1)
    # clear of the stops all the way
    _run_until_clear(env, 3 * BASE.sim.stop_margin)
    assert _advance(env, env.get_state()["x"], env.get_state()["cs"])[0] == 4 * ncl + 1
