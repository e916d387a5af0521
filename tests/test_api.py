"""Gymnasium/SB3 API conformance: checkers with warnings as errors, registration, spaces."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env
from fluidgrip_env import ENV_IDS, FluidGripEnv


def test_gymnasium_check_env_passes_headless_without_a_skip(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("FluidGrip-v4", scenario=1)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        # the checker makes the env in every render mode: "human" on a machine without a
        # display says once that it shows nothing, and is checked all the same
        check_env(env.unwrapped)
    messages = [str(w.message) for w in seen]
    assert messages and all("no frame is shown" in m for m in messages), messages


def test_sb3_check_env_without_warnings():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(FluidGripEnv(scenario=5), warn=True)


def test_make_raises_no_passive_checker_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(fluidgrip_env.LATEST, scenario="random")
        obs, _ = env.reset(seed=3)
        env.step(env.action_space.sample())
        env.close()


def test_registration_is_idempotent_and_module_prefix_works():
    before = {k: v.entry_point for k, v in gym.registry.items() if k in ENV_IDS}
    fluidgrip_env.register_envs()
    fluidgrip_env.register_envs()
    assert {k: gym.registry[k].entry_point for k in ENV_IDS} == before
    env = gym.make("fluidgrip_env:FluidGrip-v5")
    assert env.spec.max_episode_steps == env.unwrapped.k_max == 70


def test_episode_truncates_at_k_max_and_reports_metrics():
    env = gym.make("FluidGrip-v4", scenario=1)
    obs, info = env.reset(seed=0)
    plan = info["plan"]
    assert plan["phi_r"].shape == (70, 4) and plan["k_pc"].shape == (4,)
    steps = 0
    while True:
        a = env.unwrapped.reference_to_action(plan["phi_r"][steps], plan["m_r"][steps])
        obs, r, term, trunc, info = env.step(a)
        steps += 1
        assert isinstance(r, float) and isinstance(term, bool) and isinstance(trunc, bool)
        if term or trunc:
            break
    assert steps == 70 and trunc and not term
    for key in ("phases", "n_up", "n_uv", "dx_cm", "dy_cm", "q_e", "push_impulse_ns",
                "is_success"):
        assert key in info
    # the true pose and contacts are in info, never in the observation
    assert "object_position" in info and "true_contact" in info


def test_observation_holds_no_object_pose():
    """Two objects at different places give identical observations until a finger touches."""
    e1 = FluidGripEnv(scenario=1)
    e2 = FluidGripEnv(scenario={"radius": 0.015, "position": (0.002, 0.050)})
    o1, i1 = e1.reset(seed=0)
    o2, _ = e2.reset(seed=0)
    assert np.array_equal(o1, o2)
    for k in range(10):  # well before any contact (first contact ~ 0.7 s)
        a = e1.reference_to_action(i1["plan"]["phi_r"][k], i1["plan"]["m_r"][k])
        o1, *_ = e1.step(a)
        o2, *_ = e2.step(a)
        assert np.array_equal(o1, o2)


def test_plan_reference_is_expressible_as_action():
    env = FluidGripEnv()
    _, info = env.reset(seed=0)
    plan = info["plan"]
    for k in range(70):
        a = env.reference_to_action(plan["phi_r"][k], plan["m_r"][k])
        assert a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        phi, m = env.action_to_reference(a)
        # float32 carries ~7 significant digits: 1e-6 of the 90 deg stroke and of 2 M_grasp
        assert np.allclose(phi, plan["phi_r"][k], atol=1e-6 * np.pi / 2, rtol=0)
        assert np.allclose(m, plan["m_r"][k], atol=1e-6 * 0.1, rtol=0)
        assert np.array_equal(m == 0.0, plan["m_r"][k] == 0.0)


def test_spaces_and_obs_slices_cover_the_observation():
    env = FluidGripEnv()
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (8,) and env.action_space.dtype == np.float32
    assert obs.shape == env.observation_space.shape == (63,)
    covered = sorted(i for s in env.obs_slices.values() for i in range(s.start, s.stop))
    assert covered == list(range(obs.shape[0]))


def test_participating_subset_shrinks_the_action():
    env = FluidGripEnv(participating=("forefinger",))
    assert env.action_space.shape == (4,)
    obs, info = env.reset(seed=0)
    a = env.reference_to_action(info["plan"]["phi_r"][0][2:], info["plan"]["m_r"][0][2:])
    obs, *_ = env.step(a)
    assert env.observation_space.contains(obs)
