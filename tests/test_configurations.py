"""Other hands through parameters, and the ideal contact detection."""

from dataclasses import replace

import numpy as np

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.baselines.policies import PetriNetCoordination
from fluidgrip_env.params import (
    DISTAL,
    ControllerParams,
    DetectionParams,
    FingerParams,
    GripperParams,
    JointParams,
    PlanParams,
    SimParams,
)


def three_joint_hand():
    """Forefinger with three joints (proximal, middle, distal) beside a two-joint thumb."""
    mid = replace(DISTAL, link_length=0.02)
    tip = replace(DISTAL, link_length=0.015, link_mass=0.006)
    fingers = (FingerParams("thumb", (-0.03, 0.0), -1),
               FingerParams("forefinger", (0.03, 0.0), 1, joints=(JointParams(), mid, tip)))
    return GripperParams(
        fingers=fingers,
        controller=replace(ControllerParams(), torque_tolerance=(0.0012, 0.0004, 0.0004),
                           torque_volume=(1.5e-6, 3.1e-6, 3.1e-6)),
        detection=DetectionParams(on_torque=(0.003, 0.001, 0.001),
                                  off_torque=(0.0015, 0.0005, 0.0005)),
        plan=replace(PlanParams(), coupling=(1.0, 0.6, 0.5)),
        # the 6 g tip resting on its stop is a ~8e3 rad/s mode: explicit RK4 needs h = 0.125 ms
        # (at 1 ms the env ends the episode with info["failure"], as documented)
        sim=SimParams(substeps=400))


def test_a_three_joint_finger_runs_and_grasps():
    env = FluidGripEnv(scenario=1, params=three_joint_hand())
    assert env.N == 5 and env.action_space.shape == (10,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    pol = PetriNetCoordination(env)
    pol.reset(info)
    while True:
        a, _ = pol.predict(obs)
        obs, r, term, trunc, info = env.step(a)
        assert env.observation_space.contains(obs) and np.isfinite(r)
        if term or env.k >= env.k_max:
            break
    assert "failure" not in info
    assert {1, 3} <= set(info["phases"])  # both fingers reached the object together


def test_too_coarse_a_step_ends_the_episode_with_a_failure_not_nan():
    p = replace(three_joint_hand(), sim=SimParams(substeps=50))
    env = FluidGripEnv(scenario=1, params=p)
    obs, info = env.reset(seed=0)
    plan = info["plan"]
    # the hand starts at rest, so the divergence comes once the plan moves it
    for k in range(env.k_max):
        obs, r, term, trunc, info = env.step(env.reference_to_action(plan["phi_r"][k],
                                                                     plan["m_r"][k]))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if term:
            break
    assert term and "diverged" in info["failure"]


def test_ideal_detection_follows_the_true_contacts():
    env = make_env(5, detection="ideal")
    r, h = run_episode(env, PetriNetCoordination(env), seed=0)
    assert np.array_equal(h["contact"], h["true_contact"])
    assert {1, 2, 3, 5} <= set(r["phases"])
