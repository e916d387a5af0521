"""The compiled episode bookkeeping (envs/episode.py) against what the step hands out."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.coordination.petri import GraspPetriNet
from fluidgrip_env.task import TERMS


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


def test_criteria_are_the_records_at_start_after_a_step_and_after_a_restore():
    """The compiled step writes the criteria (task.judge), the env reads them: after a reset
    they say phase 1 only; every step's info holds the step entries (info.step_fields, in
    their order) and then exactly `episode_metrics()`; a restored snapshot brings its own."""
    from fluidgrip_env.envs.info import step_fields

    env = FluidGripEnv(scenario=1)
    env.reset(seed=0)
    start = env.episode_metrics()
    assert start["phases"] == [1] and not start["is_success"] and start["phase3_not_reached"]
    assert start["moved_cm"] == 0.0 and start["q_e"] == 0.0
    st = env.step_state
    keys = list(step_fields(st.ep, st.flags, st.phase, env.N))
    a = env.reference_to_action(env.plan.phi[0][env.part_joints],
                                env.plan.torque[0][env.part_joints])
    snap = None
    for k in range(40):
        _, _, _, _, info = env.step(a)
        assert list(info)[:len(keys)] == keys
        assert {k: info[k] for k in list(info)[len(keys):]} == env.episode_metrics()
        if k == 20:
            snap, at = env.get_state(), env.episode_metrics()
    assert env.episode_metrics() != at
    env.set_state(snap)
    assert env.episode_metrics() == at


def test_step_info_reads_the_criteria_when_asked_and_is_a_plain_dict_when_seen_whole():
    """info.StepInfo: one entry read reads one; whatever sees the whole dict sees every
    entry; what the caller set or deleted stays so."""
    import copy
    import pickle

    from fluidgrip_env.envs.info import STEP_ENTRIES

    env = FluidGripEnv(scenario=1)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(5):
        info = env.step(a)[4]
    want = env.episode_metrics()
    assert dict.__len__(info) == 0  # nothing built: no entry read yet
    assert "is_success" in info and "phase" in info and dict.__len__(info) == 0
    assert info["q_e"] == want["q_e"] and info.get("n_uv") == want["n_uv"]
    assert dict.__len__(info) == 2 and info.get("nothing", 7) == 7
    with pytest.raises(KeyError):
        info["nothing"]
    info["q_e"] = -1.0  # the caller's value wins over the record's
    whole = dict(info)
    assert len(info) == len(whole) == len(STEP_ENTRIES) + len(want)
    assert {k: whole[k] for k in want} == want | {"q_e": -1.0}
    for seen in ({**info}, info.copy(), copy.deepcopy(info), pickle.loads(pickle.dumps(info))):
        assert type(seen) is dict and seen.keys() == whole.keys()
    fresh = env.step(a)[4]
    del fresh["is_success"]
    assert "is_success" not in fresh and "q_e" in dict(fresh) and fresh == dict(fresh)


def test_an_info_read_later_holds_its_own_step():
    """The entries a StepInfo builds when read are those of its step, however many steps
    came after: two envs on the same actions, one info read at once, one two steps later."""
    from fluidgrip_env.policies import PetriNetCoordination

    now, later = FluidGripEnv(scenario=5), FluidGripEnv(scenario=5)
    obs, _ = now.reset(seed=2)
    later.reset(seed=2)
    policy = PetriNetCoordination(now)
    held = []
    for k in range(now.k_max):
        a, _ = policy.predict(obs)
        obs, _, _, _, info = now.step(a)
        held.append((dict(info), later.step(a)[4]))
        if k >= 2:
            want, got = held[k - 2][0], dict(held[k - 2][1])
            assert got.keys() == want.keys()
            for key, value in want.items():
                if isinstance(value, np.ndarray):
                    np.testing.assert_array_equal(got[key], value)
                else:
                    assert got[key] == value, key
    # the entries did change along the episode (scenario 5: one finger touches first)
    assert len({tuple(w["contact"]) for w, _ in held}) > 1
    assert len({tuple(w["phase"]) for w, _ in held}) > 1
