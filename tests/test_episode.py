"""The compiled episode bookkeeping (envs/episode.py) against what the step hands out."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.coordination.petri import GraspPetriNet
from fluidgrip_env.envs.episode import TERMS


@pytest.mark.parametrize("kwargs", [{}, {"participating": ("thumb",), "detection_delay": 1}])
def test_history_rows_are_the_steps_infos_and_references(kwargs):
    """The history table is written column by column in compiled code and split by name in
    Python: every column must hold what the step of that row returned (exactly: both are
    copies of the same float64 values)."""
    env = FluidGripEnv(scenario="random", **kwargs)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    infos, acts, rewards = [], [], []
    term = False
    while not term and env.k < env.k_max:
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        _, r, term, _, info = env.step(a)
        infos.append(info)
        acts.append(a)
        rewards.append(r)
    h = env.history()
    assert len(infos) == env.k_max and {k: v.shape[0] for k, v in h.items()} == {
        k: env.k_max for k in h}
    for key, name in [("phase", "phase"), ("contact", "contact"), ("u_p", "u_p"),
                      ("u_v", "u_v"), ("true_contact", "true_contact"),
                      ("obj", "object_position")]:
        col = np.array([i[name] for i in infos])
        assert h[key].dtype == col.dtype and np.array_equal(h[key], col), key
    phi_p, m_p = env.action_to_reference(np.array(acts))
    q = env.part_joints
    assert np.array_equal(h["phi_s"][:, q], phi_p) and np.array_equal(h["m_s"][:, q], m_p)
    others = np.setdiff1d(np.arange(env.N), q)
    assert np.array_equal(h["phi_s"][:, others], env.plan.phi[:, others])
    # the push impulse only grows (a norm integrated), and is the episode's figure at the end
    assert np.all(np.diff(h["push"]) >= 0.0) and h["push"][-1] == info["push_impulse_ns"]
    # each reward is its terms summed in TERMS order, and the return their running sum
    for r, i in zip(rewards, infos, strict=True):
        assert list(i["reward_terms"]) == list(TERMS)
        assert r == sum(i["reward_terms"].values())
    assert info["return"] == sum(rewards)


def test_net_records_the_first_all_grasp_sample_even_at_k_0():
    net = GraspPetriNet(2)
    net.step([True, True], 0)
    assert net.k_sp3 == 0 and net.k_sp5 is None
    net.step([False, False], 1)
    s = net.state()
    other = GraspPetriNet(2)
    other.set_state(s)
    assert (other.k_sp3, other.k_sp5, other.reached) == (0, 1, {1, 3, 5})
    assert np.array_equal(other.phase, net.phase)
