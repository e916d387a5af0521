"""The production RK4 against scipy's Radau on the same right-hand side, and a halved step."""

from dataclasses import replace

import numpy as np
import pytest

from baselines.evaluate import make_env, run_episode
from baselines.policies import NoCoordination, PetriNetCoordination
from fluidgrip_env.params import GripperParams, SimParams


@pytest.mark.parametrize("policy", [PetriNetCoordination, NoCoordination])
def test_rk4_matches_radau_on_scenario_1(policy):
    env = make_env(1)
    r, h = run_episode(env, policy(env), seed=0)
    ref = make_env(1, integrator="radau")
    r2, h2 = run_episode(ref, policy(ref), seed=0)
    assert np.array_equal(h["contact"], h2["contact"])
    assert np.array_equal(h["phase"], h2["phase"])
    assert np.array_equal(h["u_v"], h2["u_v"])
    # same valve decisions, so the trajectories differ only by integration error: RK4 at
    # h = 1 ms against Radau at rtol 1e-8 agree to well under the 1 deg angle tolerance
    assert np.abs(h["phi"] - h2["phi"]).max() < np.radians(0.05)
    for key in ("q_e", "n_uv", "n_up", "dy_cm"):
        assert r[key] == pytest.approx(r2[key], rel=0.01, abs=1e-3)


def test_halving_the_step_changes_no_contact_sample():
    base = GripperParams()
    fine = replace(base, sim=SimParams(substeps=2 * base.sim.substeps))
    for s in (1, 5, 6):
        for policy in (PetriNetCoordination, NoCoordination):
            e1, e2 = make_env(s, params=base), make_env(s, params=fine)
            r1, h1 = run_episode(e1, policy(e1), seed=0)
            r2, h2 = run_episode(e2, policy(e2), seed=0)
            assert np.array_equal(h1["contact"], h2["contact"])
            assert np.array_equal(h1["phase"], h2["phase"])
            for key in ("q_e", "n_uv", "n_up"):
                assert r1[key] == pytest.approx(r2[key], rel=0.01)
