"""Headless rendering, and spawned worker processes with the module-qualified id."""

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env  # noqa: F401  (registers the ids)


def test_rgb_array_render_is_headless():
    env = gym.make("FluidGrip-v4", scenario=3, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape == (480, 480, 3)
    assert frame.std() > 5  # a drawing, not a blank image
    env.close()
    env.close()


def _colour_count(frame, hex_colour):
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], np.uint8)
    return int(np.all(frame == rgb, axis=-1).sum())


def test_a_frame_shows_its_size_the_object_the_phases_and_the_detected_contacts():
    from fluidgrip_env.policies import PetriNetCoordination
    from fluidgrip_env.viz.frame import CONTACT_COLOR, FINGER_COLORS, OBJECT_COLOR

    env = gym.make("FluidGrip-v4", scenario=1, render_mode="rgb_array", width=320, height=240)
    u = env.unwrapped
    pol = PetriNetCoordination(u)
    obs, info = env.reset(seed=0)
    pol.reset(info)
    first = env.render()
    assert first.shape == (240, 320, 3)
    assert _colour_count(first, OBJECT_COLOR) > 100  # the object (and its legend patch)
    red_before = _colour_count(first, CONTACT_COLOR)  # the legend patch only
    while not (u.monitor.phase == 3).all():
        obs, *_ = env.step(pol.predict(obs)[0])
    grasp = env.render()
    # both fingers detected in contact: red outlines around every link
    assert _colour_count(grasp, CONTACT_COLOR) > red_before + 50
    # each finger's phase box: phase 1 filled with the finger's colour at the start, phase 3
    # in the grasp, the others blank
    boxes = u._renderer._phase_px
    for i, c in enumerate(FINGER_COLORS[:2]):
        for frame, filled in ((first, 0), (grasp, 2)):
            for k, (r0, r1, c0, c1) in enumerate(boxes[i]):
                n = _colour_count(frame[r0:r1, c0:c1], c)
                assert (n == (r1 - r0) * (c1 - c0)) if k == filled else n == 0


def test_human_mode_without_a_display_says_so_at_its_first_frame(monkeypatch):
    import warnings

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("FluidGrip-v4", render_mode="human", scenario=1)  # no refusal yet
    with pytest.warns(UserWarning, match="render_mode='human' needs a display.*no frame"):
        env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once: later frames pass without a word
        env.step(env.action_space.sample())
        assert env.render() is None
    with pytest.raises(ValueError, match=r"width must be an integer in \[64, 4096\]"):
        gym.make("FluidGrip-v4", render_mode="rgb_array", width=10)


@pytest.mark.slow
def test_spawned_subprocess_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make():
        return gym.make("fluidgrip_env:FluidGrip-v4", scenario="random")

    vec = SubprocVecEnv([make, make], start_method="spawn")
    vec.seed(3)
    obs = vec.reset()
    assert obs.shape == (2, 63)
    for _ in range(5):
        obs, r, done, info = vec.step(np.zeros((2, 8), np.float32))
        assert np.all(np.isfinite(obs))
    vec.close()
