"""FluidGrip-v7's controller structure (docs/model.md §2): pulses sized per joint,
the bumpless one-sided posture hold, the explicit release, the hold criterion with its slack,
and what they are for: better information never grasps less, in a region of the gains."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env  # noqa: F401
from fluidgrip_env.baselines import robustness as R
from fluidgrip_env.control.controller import NCW, control
from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.params import DEG, ControllerParams, MetricParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.packing import pack
from fluidgrip_env.versions import PARAMS

V7, V6 = PARAMS["FluidGrip-v7"], PARAMS["FluidGrip-v6"]


def _kernel(params):
    """The controller kernel's tables and a fresh state of `params`, both fingers touching."""
    packed = pack(params, np.array([0.05, 0.02, 0.05, 0.02]))
    N, n = params.n_joints, len(params.fingers)
    cs = np.zeros(CONTROL.size(N, n))
    view = CONTROL.views(cs, N, n)
    return packed, cs, view, np.zeros(N), np.zeros((NCW, N))


def test_the_shortest_pulse_moves_no_joint_by_a_tolerance():
    """docs/model.md's rule, at v7's parameters: one valve's shortest pulse (its duty floor, or
    the valve's switching time if longer) at the largest pressure drop the line can put across
    it (the pump's stall pressure into an empty chamber) moves its joint, at its smallest
    displacement, by less than the angle tolerance."""
    p = V7
    packed = pack(p, np.full(p.n_joints, 0.05))
    h, ta = p.hydraulics, p.sim.sample_time
    dp = h.pump_flow / h.pump_slip
    full = h.valve_conductance * dp / (dp * dp + h.p_cr ** 2) ** 0.25
    for q, jp in enumerate(p.joints()):
        duty = max(packed.joint[q, L.J_MINDUTY], h.valve_time / ta)
        move = duty * ta * full / (jp.displacement * (1.0 - jp.displacement_taper))
        assert move < p.controller.angle_tolerance, (q, np.degrees(move))
    # the rule cuts v7's duty floor where the joint is small: a tenfold floor is cut back
    wide = dataclasses.replace(p, controller=dataclasses.replace(p.controller,
                                                                 valve_min_duty=0.5))
    cut = pack(wide, np.full(p.n_joints, 0.05)).joint[:, L.J_MINDUTY]
    assert np.all(cut < 0.5) and cut[1] < cut[0]


def test_the_posture_target_does_not_jump_at_the_transfer():
    """A distal joint that closed 6 deg past phi_s (beyond either id's angle tolerance) when its
    finger's contact is detected keeps that posture (the valve stays shut) under v7's hold;
    v6's hold drains it back to phi_s."""
    phi_s = np.full(4, 0.3)
    m_s = np.array([0.05, 0.02, 0.05, 0.02])
    for params, drains in ((V7, False), (V6, True)):
        packed, cs, view, uv, cw = _kernel(params)
        view["contact"][:] = 1.0
        view["phim"][:] = phi_s + 6.0 * DEG
        view["mhat"][:] = m_s  # the torque joints at their reference: no demand
        control(cs, packed.joint, packed.scalar, packed.finger_of, phi_s, m_s, uv, cw)
        distal = [1, 3]
        assert bool(np.any(uv[distal] > 0.0)) is drains, (params is V7, uv)
        if not drains:
            assert view["poff"][distal] == pytest.approx(6.0 * DEG)
            assert view["pset"][distal].tolist() == [1.0, 1.0]
    # a finger that lags phi_s at the transfer keeps phi_s as its target (no negative offset)
    packed, cs, view, uv, cw = _kernel(V7)
    view["contact"][:] = 1.0
    view["phim"][:] = phi_s - 6.0 * DEG
    control(cs, packed.joint, packed.scalar, packed.finger_of, phi_s, m_s, uv, cw)
    assert view["poff"].tolist() == [0.0, 0.0, 0.0, 0.0]


def test_a_finger_asked_to_press_seeks_the_contact():
    """The guarded move: asked to press (M_s > 0) without a detected contact, its angle 1 deg
    short of phi_s (inside the dead band), a finger closes under v7; under v6 it rests there
    (the deadlock of a waiting finger that lost its contact, docs/calibration.md)."""
    phi_s = np.full(4, 0.3)
    for params, closes in ((V7, True), (V6, False)):
        m_s = np.array([j.hold_torque for f in params.fingers for j in f.joints])  # M_hold
        packed, cs, view, uv, cw = _kernel(params)
        view["phim"][:] = phi_s - 1.0 * DEG
        up = control(cs, packed.joint, packed.scalar, packed.finger_of, phi_s, m_s, uv, cw)
        assert (up > 0.0 and bool(uv.all())) is closes, (params is V7, up, uv)
        # without a torque reference both rest inside the dead band
        control(cs, packed.joint, packed.scalar, packed.finger_of, phi_s, np.zeros(4), uv, cw)
        assert not uv.any()


def test_a_torque_reference_inside_the_release_band_counts_as_zero():
    """In contact, a torque reference within release_band of M_grasp gives the commands of an
    exact zero; one just outside it presses."""
    mg = np.array([0.05, 0.02, 0.05, 0.02])
    band = V7.controller.release_band

    def commands(m_s):
        packed, cs, view, uv, cw = _kernel(V7)
        view["contact"][:] = 1.0
        view["phim"][:] = 0.3
        view["mhat"][:] = 0.2 * mg  # pressing a little: a zero reference relaxes it
        view["tmode"][:] = 1.0
        up = control(cs, packed.joint, packed.scalar, packed.finger_of, np.full(4, 0.3), m_s,
                     uv, cw)
        return up, uv.copy()

    zero = commands(np.zeros(4))
    assert zero[0] < 0.0  # draining: the release
    for frac in (0.5 * band, -0.5 * band, 0.95 * band):
        up, uv = commands(frac * mg)
        assert up == zero[0] and np.array_equal(uv, zero[1]), frac
    up, _ = commands(0.6 * mg)  # well above the estimate: fills
    assert up > 0.0
    with pytest.raises(ValueError, match=r"ControllerParams.release_band must be finite and in"):
        ControllerParams(release_band=0.5)


def test_a_small_torque_bias_no_longer_blocks_the_release():
    """The Petri net with +2.5 % of M_grasp on every torque reference (a + 0.25 * 0.05 on the
    action's torque half) still reaches phase 5 on scenario 1 under v7; under v6 it does not."""
    for env_id, released in (("FluidGrip-v7", True), ("FluidGrip-v6", False)):
        env = gym.make(env_id, scenario=1)
        from fluidgrip_env.policies import PetriNetCoordination

        pol = PetriNetCoordination(env)
        obs, info = env.reset(seed=0)
        pol.reset(info)
        n = env.action_space.shape[0] // 2
        while True:
            a, _ = pol.predict(obs)
            a = np.array(a, np.float32)
            a[n:] = np.clip(a[n:] + R.STEP * R.BIAS, -1.0, 1.0)
            obs, _, te, tr, info = env.step(a)
            if te or tr:
                break
        assert (5 in info["phases"]) is released, (env_id, info["phases"])
        env.close()


def test_the_hold_criterion_has_one_sample_of_slack_at_v7():
    env = gym.make("FluidGrip-v7", scenario=1).unwrapped
    task = env.task
    assert task.hold_samples == 7  # 0.7 s of the planned hold at 0.1 s
    assert task.hold_needed == 6
    assert gym.make("FluidGrip-v6", scenario=1).unwrapped.task.hold_needed == 7
    # the slack is whole samples of the sample time: none below half a sample
    assert MetricParams(hold_slack=0.04).hold_slack == 0.04
    from fluidgrip_env.task import GraspTask

    t = GraspTask(env.weights, MetricParams(hold_slack=0.04), env.plan.torque, env.m_grasp,
                  env.sim.packed.finger_of, env.part_fingers, 0.1)
    assert t.hold_needed == 7
    # judged on the episode: a good grasp holds at least hold_needed samples
    obs, info = env.reset(seed=0)
    from fluidgrip_env.policies import PetriNetCoordination

    pol = PetriNetCoordination(env)
    pol.reset(info)
    while True:
        obs, _, te, tr, info = env.step(pol.predict(obs)[0])
        if te or tr:
            break
    assert info["is_success"] and info["held_samples"] >= task.hold_needed


def test_the_true_plan_grasps_no_less_than_the_planned_one():
    """On 40 random objects (reset seeds of none of the benchmarks), the Petri net with the plan
    made for the true object is not significantly below its run with the planned one (exact
    McNemar, p < 0.05), and it grasps at least as many."""
    seeds = range(7000, 7040)
    planned = R.success(V7, seeds)
    true = R.success(V7, seeds, true_plan=True)
    test = R.mcnemar(true, planned)
    assert not test["below"], test
    assert true.sum() >= planned.sum(), (true.sum(), planned.sum())


def test_a_perturbation_of_the_stencil_keeps_the_claims():
    """One point of the +-10 % stencil (the relative torque tolerance x1.1): every hard claim
    holds with the model's and with ideal detection, and the entries stay >= 55."""
    p = R.scaled(V7, {"torque_tolerance_rel": 1.1})
    a, b = R.paper(p), R.paper(p, detection="ideal")
    assert not a["broken"] and not b["broken"], (a["broken"], b["broken"])
    assert a["entries"] >= R.ENTRIES_REGION_MIN
    # every positive gain of the controller is perturbed, the new ones among them
    assert {"free_flow_gain", "valve_min_duty", "release_band"} <= set(R.gains(V7))
    assert len(R.gains(V7)) == 18 and len(R.stencil(V7, R.Sets(combinations=3))) == 39
