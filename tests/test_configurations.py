"""Other hands through parameters, and the ideal contact detection."""

from dataclasses import replace

import numpy as np

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.params import (
    SimParams,
)
from fluidgrip_env.policies import PetriNetCoordination


def test_a_three_joint_finger_runs_and_grasps(three_joint_hand):
    env = FluidGripEnv(scenario=1, params=three_joint_hand)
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


def test_too_coarse_a_step_ends_the_episode_with_a_failure_not_nan(three_joint_hand):
    p = replace(three_joint_hand, sim=SimParams(substeps=50))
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
