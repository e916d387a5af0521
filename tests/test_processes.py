"""Bit-identical episodes across processes: spawned workers and SubprocVecEnv."""

import hashlib
from multiprocessing import get_context

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # spawned processes


def episode_digest(seed):
    import gymnasium as gym

    import fluidgrip_env  # noqa: F401

    env = gym.make("fluidgrip_env:FluidGrip-v4", scenario="random", sensor_noise=True)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    h = hashlib.sha256(obs.tobytes())
    for _ in range(70):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 8).astype(np.float32))
        h.update(obs.tobytes())
        h.update(np.float64(r).tobytes())
        if term or trunc:
            break
    return h.hexdigest()


def test_spawned_process_reproduces_the_episode_bit_for_bit():
    local = [episode_digest(s) for s in (0, 1)]
    with get_context("spawn").Pool(1) as pool:
        remote = pool.map(episode_digest, [0, 1])
    assert local == remote
    assert local[0] != local[1]


def test_subproc_vec_env_matches_dummy_vec_env():
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def make():
        return gym.make("fluidgrip_env:FluidGrip-v4", scenario="random", sensor_noise=True)

    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (30, 2, 8)).astype(np.float32)
    outs = []
    for cls in (DummyVecEnv, SubprocVecEnv):
        kw = {"start_method": "spawn"} if cls is SubprocVecEnv else {}
        vec = cls([make, make], **kw)
        vec.seed(5)
        seq = [vec.reset()]
        for a in acts:
            obs, r, done, info = vec.step(a)
            seq.append(obs)
            seq.append(r)
        vec.close()
        outs.append(seq)
    for a, b in zip(outs[0], outs[1], strict=True):
        # DummyVecEnv buffers rewards as float32, SubprocVecEnv passes the float64 through
        assert np.array_equal(np.asarray(a, np.float32), np.asarray(b, np.float32))
