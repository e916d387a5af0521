"""The production RK4 against scipy's Radau on the same right-hand side, and a halved step."""

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.params import GripperParams, SimParams
from fluidgrip_env.policies import NoCoordination, PetriNetCoordination

pytestmark = pytest.mark.slow  # Radau references of the 12 paper runs

POLICIES = [PetriNetCoordination, NoCoordination]
# Metrics compared within 1 %; the object displacements also within 1e-3 cm absolute (10 um,
# 1 % of the smallest displacement that matters), since symmetric scenarios move it by ~0.


def _same_metrics(r1, r2):
    for key in ("q_e", "n_uv", "n_up"):
        assert r1[key] == pytest.approx(r2[key], rel=0.01)
    for key in ("dx_cm", "dy_cm"):
        assert r1[key] == pytest.approx(r2[key], rel=0.01, abs=1e-3)


@pytest.mark.parametrize("scenario", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("policy", POLICIES)
def test_rk4_matches_radau(scenario, policy):
    env = make_env(scenario)
    r, h = run_episode(env, policy(env), seed=0)
    ref = make_env(scenario, integrator="radau")
    r2, h2 = run_episode(ref, policy(ref), seed=0)
    assert np.array_equal(h["contact"], h2["contact"])
    assert np.array_equal(h["phase"], h2["phase"])
    # the same valve decisions; a pulse width modulated valve's duty (v7) is set from the
    # measured pressures, which carry the integration error: within 1 % of a sample (worst
    # seen 0.5 %)
    assert np.array_equal(h["u_v"] > 0.0, h2["u_v"] > 0.0)
    assert np.abs(h["u_v"] - h2["u_v"]).max() < 0.01
    # same valve decisions, so the trajectories differ only by integration error: RK4 at
    # h <= 3.1 ms against Radau at rtol 1e-8 (worst seen 0.032 deg at v7), far under the
    # controller's angle tolerance
    assert np.abs(h["phi"] - h2["phi"]).max() < np.radians(0.05)
    _same_metrics(r, r2)


@pytest.mark.parametrize("scenario", [1, 2, 3, 4, 5, 6])
def test_halving_the_step_changes_no_contact_sample(scenario):
    base = GripperParams()
    fine = replace(base, sim=SimParams(substeps=2 * base.sim.substeps))
    for policy in POLICIES:
        e1, e2 = make_env(scenario, params=base), make_env(scenario, params=fine)
        r1, h1 = run_episode(e1, policy(e1), seed=0)
        r2, h2 = run_episode(e2, policy(e2), seed=0)
        assert np.array_equal(h1["contact"], h2["contact"])
        assert np.array_equal(h1["phase"], h2["phase"])
        _same_metrics(r1, r2)
