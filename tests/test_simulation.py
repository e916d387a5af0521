"""The simulation under the env (`envs/simulation.py`) used on its own, without Gymnasium."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.envs.simulation import GraspSimulation
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.task import E_K, E_REWARD


@pytest.mark.parametrize("integrator", ["rk4", "radau"])
def test_a_simulation_alone_steps_as_the_env_does(integrator):
    # the env is glue: the same object and actions through the bare simulation give the
    # env's observations, rewards and criteria bit for bit
    steps = 70 if integrator == "rk4" else 8  # Radau is the slow reference
    env = FluidGripEnv(scenario=3, integrator=integrator)
    sim = GraspSimulation(integrator=integrator)
    obs, _ = env.reset(seed=0)
    sim.start(SCENARIOS[3])
    assert np.array_equal(sim.observation, obs)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        assert sim.step(a, None) == term
        assert np.array_equal(sim.observation, obs)
        assert sim.state.ep[E_K] == env.k and float(sim.state.ep[E_REWARD]) == r
    assert sim.criteria() == env.episode_metrics()


def test_a_simulation_snapshot_restores_its_episode():
    sim = GraspSimulation()
    sim.start(SCENARIOS[1])
    a = sim.reference_to_action(sim.plan.phi[0][sim.part_joints], np.zeros(sim.Np))
    for _ in range(20):
        sim.step(a, None)
    snap = sim.get_state()
    for _ in range(20):
        sim.step(a, None)
    later = sim.observation.copy()
    with pytest.raises(ValueError, match="state\\['x'\\] must be finite"):
        sim.set_state(snap | {"x": np.full_like(snap["x"], np.nan)})
    assert sim.k == 40  # the bad snapshot changed nothing
    sim.set_state(snap)
    assert sim.k == 20
    for _ in range(20):
        sim.step(a, None)
    assert np.array_equal(sim.observation, later)


def test_a_simulation_steps_only_after_its_start():
    sim = GraspSimulation()
    with pytest.raises(RuntimeError, match="start"):
        sim.step(np.zeros(sim.n_action, np.float32), None)


def test_a_simulation_checks_its_arguments():
    with pytest.raises(ValueError, match="integrator must be 'rk4' or 'radau'"):
        GraspSimulation(integrator="euler")
    with pytest.raises(ValueError, match="participating must be distinct finger names"):
        GraspSimulation(participating=("pinky",))
