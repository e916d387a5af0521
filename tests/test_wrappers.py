"""Phase actions: the Petri net expressed as phases gives the same episode."""

import numpy as np
import pytest

from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.policies import PetriNetCoordination, PetriNetPhases, PhaseActionWrapper


@pytest.mark.parametrize("s", [1, 5, 6])
def test_phase_interface_reproduces_the_petri_net(s):
    env = make_env(s)
    r1, h1 = run_episode(env, PetriNetCoordination(env), seed=0)
    wrapped = PhaseActionWrapper(make_env(s))
    r2, h2 = run_episode(wrapped, PetriNetPhases(wrapped), seed=0)
    for key in ("phi_s", "m_s", "phi", "u_v"):
        assert np.array_equal(h1[key], h2[key])
    assert r1 == r2


def test_phase_wrapper_rejects_bad_phases():
    env = PhaseActionWrapper(make_env(1))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="integers in 0..4"):
        env.step(np.array([5, 0]))
    env.step(np.array([0, 0]))
