"""One evaluation path for every policy (scripted or SB3): run episodes, collect the metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import fluidgrip_env  # noqa: F401  (registers the ids)

RECORD_KEYS = ("phases", "n_up", "n_uv", "dx_cm", "dy_cm", "q_e", "push_impulse_ns",
               "is_success", "phase3_not_reached", "return")


def run_episode(env, policy, seed: int | None = None, options: dict | None = None):
    """Roll out one episode; returns (record, history). `policy` has SB3's predict()."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset(info)
    start = True
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]), deterministic=True)
        start = False
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    record = {k: info[k] for k in RECORD_KEYS}
    record["object"] = env.unwrapped._object_info()
    if "failure" in info:
        record["failure"] = info["failure"]
    return record, env.unwrapped.history()


def make_env(scenario, **kwargs):
    return gym.make("FluidGrip-v0", scenario=scenario, **kwargs)
