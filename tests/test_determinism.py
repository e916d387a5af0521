"""Same seed, same trajectory, bit for bit; pickling, copying and state restore continue exactly."""

import copy
import pickle

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv


def rollout(env, seed, n=70, rng_seed=1):
    rng = np.random.default_rng(rng_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards, infos = [], []
    for _ in range(n):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        infos.append(info["reward_terms"])
        if term:
            break
    return np.array(out), rewards, infos


@pytest.mark.parametrize("kwargs", [{"scenario": "random"},
                                    {"scenario": 6, "sensor_noise": True}])
def test_two_envs_same_seeds_identical(kwargs):
    for seed in (0, 7, 123):
        a = rollout(FluidGripEnv(**kwargs), seed)
        b = rollout(FluidGripEnv(**kwargs), seed)
        assert np.array_equal(a[0], b[0])
        assert a[1] == b[1] and a[2] == b[2]


def test_an_env_reused_after_episodes_runs_the_next_as_a_fresh_one():
    """reset refills the arrays the compiled step is bound to, in place: a new object, plant and
    controller state must reach it, also after set_state replaced those arrays."""
    used = FluidGripEnv(scenario="random")
    rollout(used, 0)
    used.set_state(used.get_state())
    rollout(used, 3)
    again = rollout(used, 7)
    fresh = rollout(FluidGripEnv(scenario="random"), 7)
    assert np.array_equal(again[0], fresh[0])
    assert again[1] == fresh[1] and again[2] == fresh[2]


def test_different_seeds_differ_for_random_objects():
    env = FluidGripEnv(scenario="random")
    env.reset(seed=1)
    o1 = env.object
    env.reset(seed=2)
    assert env.object != o1


def test_seed_then_unseeded_resets_reproduce():
    env1 = FluidGripEnv(scenario="random")
    env2 = FluidGripEnv(scenario="random")
    env1.reset(seed=5)
    env2.reset(seed=5)
    for _ in range(3):
        env1.reset()
        env2.reset()
        assert env1.object == env2.object


@pytest.mark.parametrize("how", ["pickle", "deepcopy", "state"])
def test_copy_continues_identically(how):
    env = FluidGripEnv(scenario=5, sensor_noise=True)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (40, 8)).astype(np.float32)
    for a in acts[:20]:
        env.step(a)
    if how == "pickle":
        other = pickle.loads(pickle.dumps(env))
    elif how == "deepcopy":
        other = copy.deepcopy(env)
    else:
        other = FluidGripEnv(scenario=5, sensor_noise=True)
        other.reset(seed=999)
        other.set_state(copy.deepcopy(env.get_state()))
    for a in acts[20:]:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = other.step(a)
        assert np.array_equal(o1, o2) and r1 == r2
    assert env.episode_metrics() == other.episode_metrics()
