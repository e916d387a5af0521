"""Residual actions over the Petri net: zero output is the Petri net, bit for bit."""

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env  # noqa: F401
from fluidgrip_env.baselines.evaluate import run_episode
from fluidgrip_env.policies import PetriNetCoordination, ResidualActionWrapper
from fluidgrip_env.scenarios import SCENARIOS


class Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(8, np.float32), None  # 2 references x 4 participating joints


def _trace(env, policy, seed):
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset(info)
    out, start = [obs], True
    while True:
        a, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, {k: v for k, v in info.items() if k != "reward_terms"}))
        if term or trunc:
            return out


@pytest.mark.parametrize("scenario,noise", [(1, False), (5, False), (6, True), ("random", True)])
def test_zero_residual_is_the_petri_net_bit_for_bit(scenario, noise, bitwise_equal):
    sc = SCENARIOS[scenario] if isinstance(scenario, int) else scenario
    plain = gym.make("FluidGrip-v4", scenario=sc, sensor_noise=noise)
    want = _trace(plain, PetriNetCoordination(plain), seed=7)
    wrapped = ResidualActionWrapper(gym.make("FluidGrip-v4", scenario=sc, sensor_noise=noise))
    got = _trace(wrapped, Zero(), seed=7)
    assert bitwise_equal(got, want)


def test_a_residual_changes_the_references_by_its_scale():
    env = ResidualActionWrapper(gym.make("FluidGrip-v4", scenario=SCENARIOS[1]), scale=0.5)
    env.reset(seed=0)
    base = env.base_action()
    r = np.full(8, 0.2, np.float32)
    env.step(r)
    u = env.unwrapped
    # the sum is formed in float64, as the wrapper forms it; 1e-12 covers the affine map's
    # rounding (references of order 0.1 rad and 0.1 N m)
    phi_s, m_s = u.action_to_reference(base.astype(np.float64) + 0.5 * r.astype(np.float64))
    hist = u.history()
    assert np.allclose(hist["phi_s"][0], phi_s, rtol=0, atol=1e-12)
    assert np.allclose(hist["m_s"][0], m_s, rtol=0, atol=1e-12)


def test_residual_actions_and_scales_are_checked():
    env = ResidualActionWrapper(gym.make("FluidGrip-v4", scenario=SCENARIOS[1]))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(8))
    env.reset(seed=0)
    for bad in (np.zeros(3), np.array([0.0, np.nan] * 4)):
        with pytest.raises(ValueError, match="residual action must be"):
            env.step(bad)
    for scale in (0.0, -1.0, 3.0, float("nan"), True, "0.2"):
        with pytest.raises(ValueError, match="residual scale must be"):
            ResidualActionWrapper(gym.make("FluidGrip-v4"), scale=scale)


def test_the_residual_wrapper_runs_through_the_evaluation_path():
    env = ResidualActionWrapper(gym.make("FluidGrip-v4", scenario=SCENARIOS[5]))
    rec, hist = run_episode(env, Zero(), seed=0)
    plain = gym.make("FluidGrip-v4", scenario=SCENARIOS[5])
    want, _ = run_episode(plain, PetriNetCoordination(plain), seed=0)
    assert rec == want and rec["phases"] == [1, 2, 3, 4, 5]
