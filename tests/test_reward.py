"""The reward pays for the grasp: the Petri net beats degenerate policies and the plan."""

import numpy as np
import pytest

from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.policies import PetriNetCoordination


class CopyMeasured:
    """w_s := the measured state (zero deviation by construction; the hand never moves)."""

    def __init__(self, env):
        self.u = env.unwrapped

    def predict(self, obs, **_):
        s = self.u.obs_slices
        phi = obs[s["angle"]].astype(float)
        m = obs[s["torque_estimate"]].astype(float) * self.u.m_grasp
        return np.clip(self.u.reference_to_action(np.clip(phi, 0, None), m), -1, 1), None


class HandOpen:
    def __init__(self, env):
        self.u = env.unwrapped

    def predict(self, obs, **_):
        return self.u.reference_to_action(np.zeros(4), np.zeros(4)), None


class Uniform:
    def __init__(self, env, seed=0):
        self.rng = np.random.default_rng(seed)
        self.shape = env.action_space.shape

    def predict(self, obs, **_):
        return self.rng.uniform(-1, 1, self.shape).astype(np.float32), None


@pytest.mark.parametrize("s", [1, 3, 4, 5, 6])
def test_petri_net_clearly_beats_degenerate_policies(paper_runs, s):
    lc = paper_runs[("petri-net", s)]["return"]
    for make in (CopyMeasured, HandOpen, Uniform):
        env = make_env(s)
        r, _ = run_episode(env, make(env), seed=0)
        # "clearly": by more than the grasp bonus alone (5 of the 10 task points)
        assert lc > r["return"] + 5.0, (make.__name__, lc, r["return"])


@pytest.mark.parametrize("s", [1, 2, 3, 5, 6])
def test_petri_net_not_below_the_plan(paper_runs, s):
    """Per scenario, except S4, where the paper's own tables have LC moving the object more
    (Δy 0.63 against 0.58) and v7's plan earns 0.2 more for it (docs/model.md)."""
    assert paper_runs[("petri-net", s)]["return"] >= paper_runs[("no-coordination", s)]["return"]


def test_reward_is_the_sum_of_its_terms_and_weights_apply():
    env = make_env(5, reward_weights={"valve": 0.0, "grasp": 10.0})
    obs, info = env.reset(seed=0)
    pol = PetriNetCoordination(env)
    pol.reset(info)
    total = bonus = 0.0
    while True:
        a, _ = pol.predict(obs)
        obs, r, term, trunc, info = env.step(a)
        terms = info["reward_terms"]
        assert r == pytest.approx(sum(terms.values()), abs=1e-12)
        assert terms["valve"] == 0.0
        total += r
        bonus += terms["grasp"] + terms["release"]
        if term or trunc:
            break
    assert info["return"] == pytest.approx(total)
    assert bonus == 15.0  # grasp (10, the weight given) + release (5) paid once each
