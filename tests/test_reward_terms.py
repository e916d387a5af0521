"""Each reward term against its formula (the env docstring's table), step by step, from the
episode's history (true angles and torques, commanded references, valve and pump commands,
object positions) and the observation's torque estimate."""

import numpy as np
import pytest

from fluidgrip_env.baselines.evaluate import make_env
from fluidgrip_env.policies import NoCoordination, PetriNetCoordination

# float64 sums of at most 35 samples x 4 joints; the hold term reads M_hat from the float32
# observation, a relative rounding of 6e-8 on values near 1
ABS = 1e-9
ABS_OBS = 1e-6


def _episode(policy_cls, scenario, seed):
    env = make_env(scenario)
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    pol = policy_cls(env)
    pol.reset(info)
    steps = []
    while True:
        a, _ = pol.predict(obs)
        obs, r, term, trunc, info = env.step(a)
        steps.append((obs, r, info))
        if term or trunc:
            break
    return u, steps


@pytest.fixture(scope="module", params=[(PetriNetCoordination, 1, 0),
                                        (PetriNetCoordination, "random", 3),
                                        (NoCoordination, 5, 0)],
                ids=["petri-S1", "petri-random", "plan-S5"])
def episode(request):
    return _episode(*request.param)


def _terms(steps, name):
    return np.array([info["reward_terms"][name] for _, _, info in steps])


def test_deviation_is_the_weighted_term_of_q_e(episode):
    u, steps = episode
    h, w = u.history(), u.weights["deviation"]
    guard = u.params.metrics.angle_guard
    k_r = 1.0 / (2.0 * float(np.max(u.m_grasp)))  # K_R: one reciprocal torque (eq. 19)
    q = u.part_joints
    for k in range(len(steps)):
        phi_s, phi = h["phi_s"][k, q], h["phi"][k, q]
        rel = (phi_s - phi) / np.maximum(np.abs(phi_s), guard)
        dq = np.sum(rel ** 2 + (k_r * (h["m_s"][k, q] - h["m"][k, q])) ** 2)
        assert _terms(steps, "deviation")[k] == pytest.approx(-w * dq, abs=ABS)


def test_valve_term_counts_open_valves(episode):
    u, steps = episode
    h, w = u.history(), u.weights["valve"]
    opened = np.sum(h["u_v"][: len(steps)] > 0, axis=1)
    assert np.allclose(_terms(steps, "valve"), -w * opened, atol=ABS)


def test_pump_term_counts_direction_changes(episode):
    u, steps = episode
    h, w = u.history(), u.weights["pump"]
    sign = np.sign(h["u_p"][: len(steps)])
    prev = np.concatenate([[0.0], sign[:-1]])  # the pump is still before the first sample
    assert np.allclose(_terms(steps, "pump"), -w * np.abs(sign - prev) / 2, atol=ABS)


def test_movement_term_is_the_objects_travel_in_cm(episode):
    u, steps = episode
    h, w = u.history(), u.weights["movement"]
    pos = np.vstack([u.get_state()["obj0"], h["obj"][: len(steps)]])
    travel_cm = 100.0 * np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert np.allclose(_terms(steps, "movement"), -w * travel_cm, atol=ABS)


def test_grasp_and_release_bonuses_are_paid_once_when_their_phases_are_reached(episode):
    u, steps = episode
    w = u.weights
    phases = [np.asarray(info["phase"]) for _, _, info in steps]
    all3 = [k for k, p in enumerate(phases) if np.all(p >= 3)]
    expected = np.zeros(len(steps))
    if all3:
        expected[all3[0]] = w["grasp"]
    assert np.allclose(_terms(steps, "grasp"), expected, atol=0)
    # the release bonus: once, when every finger is in phase 5 after phase 3, the grasp good
    paid = np.flatnonzero(_terms(steps, "release"))
    good = steps[-1][2]["is_success"]
    assert len(paid) == (1 if good else 0)
    if good:
        k = int(paid[0])
        assert np.all(phases[k] == 5) and all3 and all3[0] < k
        assert not np.all(phases[k - 1] == 5)
        assert _terms(steps, "release")[k] == w["release"]


def test_hold_term_rewards_the_torque_estimate_near_m_grasp_for_the_planned_hold(episode):
    u, steps = episode
    w = u.weights["hold"]
    te = u.obs_slices["torque_estimate"]
    q = u.part_joints
    paid = 0
    for obs, _, info in steps:
        term = info["reward_terms"]["hold"]
        if np.all(np.asarray(info["phase"]) == 3) and paid < u.hold_samples:
            rel = obs[te][q].astype(float) - 1.0  # M_hat / M_grasp - 1
            assert term == pytest.approx(w * float(np.mean(np.exp(-rel ** 2))), abs=ABS_OBS)
            paid += 1
        else:
            assert term == 0.0
    if any(np.all(np.asarray(info["phase"]) == 3) for _, _, info in steps):
        assert paid > 0


def test_the_episodes_exercise_every_term():
    # the Petri net grasps scenario 1: every term is paid or charged somewhere in it
    u, steps = _episode(PetriNetCoordination, 1, 0)
    assert steps[-1][2]["is_success"]
    for name in u.weights:
        assert np.any(_terms(steps, name) != 0.0), name
