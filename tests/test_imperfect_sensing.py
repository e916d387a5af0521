"""Sensor noise, detection delay and a wrong detector model, drawn/applied as documented."""

import numpy as np
import pytest

from fluidgrip_env.baselines.cli import main
from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.envs.fluidgrip import DEFAULT_NOISE
from fluidgrip_env.policies import NoCoordination, PetriNetCoordination


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_petri_net_completes_scenario_1_at_the_default_noise(seed):
    env = make_env(1, sensor_noise=True)
    r, _ = run_episode(env, PetriNetCoordination(env), seed=seed)
    assert r["is_success"], r["phases"]


def test_noise_is_drawn_from_the_env_rng_with_the_documented_sigma():
    env = make_env(2, sensor_noise=True).unwrapped
    env.reset(seed=0)
    quiet = make_env(2).unwrapped
    quiet.reset(seed=0)
    d = []
    for k in range(8):  # before the closing starts both plants are identical
        a = quiet.reference_to_action(quiet.plan.phi[k], quiet.plan.torque[k])
        o1, *_ = env.step(a)
        o2, *_ = quiet.step(a)
        s = env.obs_slices["angle"]
        d.append(o1[s] - o2[s])
    d = np.concatenate(d)
    # 32 draws of sigma 0.1 deg: the sample std lies within +-40 % of sigma (chi-square, 99.9 %)
    assert 0.6 * DEFAULT_NOISE[0] < d.std() < 1.4 * DEFAULT_NOISE[0]


def test_detection_delay_shifts_the_first_contact_by_d_samples():
    def first_contact(delay):
        env = make_env(1, detection_delay=delay)
        _, h = run_episode(env, NoCoordination(env), seed=0)
        return int(np.argmax(h["contact"].any(axis=1)))

    assert first_contact(2) == first_contact(0) + 2


def test_detector_model_error_biases_the_torque_estimate():
    exact = make_env(1).unwrapped
    wrong = make_env(1, detector_model_error=0.2).unwrapped
    exact.reset(seed=0)
    wrong.reset(seed=0)
    for k in range(12):  # free closing: identical plants, only the estimate differs
        a = exact.reference_to_action(exact.plan.phi[k], exact.plan.torque[k])
        o1, *_ = exact.step(a)
        o2, *_ = wrong.step(a)
    s = exact.obs_slices
    phi = o1[s["angle"]].astype(float)
    joints = exact.params.joints()
    tau_e = np.array([j.return_torque + j.return_stiffness * p for j, p in zip(joints, phi,
                                                                                 strict=True)])
    diff = (o2[s["torque_estimate"]] - o1[s["torque_estimate"]]) * exact.m_grasp
    # float32 observations: ~1e-7 relative of values of order 1
    assert np.allclose(diff, -0.2 * tau_e, atol=1e-6)


def test_cli_passes_the_imperfect_detection_options(capsys):
    import json

    assert main(["evaluate", "--scenario", "1", "--policy", "petri-net", "--noise",
                 "--detection-delay", "1", "--model-error", "0.1", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert rec["is_success"]
    assert main(["evaluate", "--scenario", "1", "--detection-delay", "11"]) == 2
    assert "detection_delay must be an integer in [0, 10]" in capsys.readouterr().err
