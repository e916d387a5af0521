"""Headless rendering, and spawned worker processes with the module-qualified id."""

import gymnasium as gym
import numpy as np
import pytest


def test_rgb_array_render_is_headless():
    env = gym.make("FluidGrip-v2", scenario=3, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # a drawing, not a blank image
    env.close()
    env.close()


def test_spawned_subprocess_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make():
        return gym.make("fluidgrip_env:FluidGrip-v2", scenario="random")

    vec = SubprocVecEnv([make, make], start_method="spawn")
    vec.seed(3)
    obs = vec.reset()
    assert obs.shape == (2, 63)
    for _ in range(5):
        obs, r, done, info = vec.step(np.zeros((2, 8), np.float32))
        assert np.all(np.isfinite(obs))
    vec.close()
