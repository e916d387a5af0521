"""The env's core (`envs/core.py`) and its simulation (`simulation/physics.py`) on their own,
without Gymnasium."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.envs.config import EnvConfig
from fluidgrip_env.envs.core import EnvCore
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.task import E_K, E_REWARD


@pytest.mark.parametrize("integrator", ["rk4", "radau"])
def test_a_core_alone_steps_as_the_env_does(integrator):
    # the env is glue: the same object and actions through the bare core give the
    # env's observations, rewards and criteria bit for bit
    steps = 70 if integrator == "rk4" else 8  # Radau is the slow reference
    env = FluidGripEnv(scenario=3, integrator=integrator)
    core = EnvCore(integrator=integrator)
    obs, _ = env.reset(seed=0)
    core.start(SCENARIOS[3])
    assert np.array_equal(core.observation, obs)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        assert core.step(a, None) == term
        assert np.array_equal(core.observation, obs)
        assert core.state.ep[E_K] == env.k and float(core.state.ep[E_REWARD]) == r
    assert core.criteria() == env.episode_metrics()


def test_a_core_snapshot_restores_its_episode():
    core = EnvCore()
    core.start(SCENARIOS[1])
    a = core.reference_to_action(core.plan.phi[0][core.part_joints], np.zeros(core.Np))
    for _ in range(20):
        core.step(a, None)
    snap = core.get_state()
    for _ in range(20):
        core.step(a, None)
    later = core.observation.copy()
    with pytest.raises(ValueError, match="state\\['x'\\] must be finite"):
        core.set_state(snap | {"x": np.full_like(snap["x"], np.nan)})
    assert core.k == 40  # the bad snapshot changed nothing
    core.set_state(snap)
    assert core.k == 20
    for _ in range(20):
        core.step(a, None)
    assert np.array_equal(core.observation, later)


def test_a_core_steps_only_after_its_start():
    core = EnvCore()
    with pytest.raises(RuntimeError, match="start"):
        core.step(np.zeros(core.n_action, np.float32), None)


def test_a_core_checks_its_arguments():
    with pytest.raises(ValueError, match="integrator must be 'rk4' or 'radau'"):
        EnvCore(integrator="euler")
    with pytest.raises(ValueError, match="participating must be distinct finger names"):
        EnvCore(participating=("pinky",))


def test_the_simulation_alone_starts_reads_and_restores():
    from fluidgrip_env.params import GripperParams, ObjectParams
    from fluidgrip_env.plan import make_plan
    from fluidgrip_env.scenarios import PLANNED_OBJECT
    from fluidgrip_env.simulation.physics import GraspSimulation, ObjectOverlapError

    p = GripperParams()
    sim = GraspSimulation(EnvConfig(params=p), make_plan(p, PLANNED_OBJECT).grasp_torque)
    obj = SCENARIOS[1]
    O, x, cs = sim.initial(obj)
    sim.O[:], sim.x[:], sim.cs[:] = O, x, cs
    sim.start(obj)
    r = sim.readings()
    assert np.array_equal(r["angles"], x[:sim.N]) and r["object_position"] == obj.position
    assert not r["contacts"].any()  # open fingers, no object touched
    assert np.array_equal(r["chamber_pressures"], sim.chamber_pressures())
    snap = sim.get_state()
    sim.x[0] += 0.1
    sim.restore(snap)
    assert np.array_equal(sim.x, x) and sim.object is obj
    with pytest.raises(ValueError, match=r"state\['x'\] must be finite"):
        sim.check_state(snap | {"x": np.full_like(x, np.nan)})
    with pytest.raises(ObjectOverlapError, match="overlaps or touches an open finger"):
        sim.check_clear(ObjectParams(radius=0.05, position=(0.0, 0.0475)))


def test_one_frozen_config_is_shared_by_the_env_the_core_and_the_simulation():
    import dataclasses

    from fluidgrip_env import FluidGripVectorEnv

    env = FluidGripEnv(sensor_noise=True, reward_weights={"valve": 0.0}, lookahead=2)
    c = env.config
    assert env.core.config is c and env.core.sim.config is c
    # normalised once: the noise's sigmas, every weight, the fingers by name
    assert c.sensor_noise == env.core.sim.noise and c.noisy
    assert c.reward_weights["valve"] == 0.0 and c.reward_weights["release"] == 5.0
    assert c.participating == ("thumb", "forefinger")
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.lookahead = 4
    with pytest.raises(TypeError):
        c.reward_weights["valve"] = 1.0  # a read-only mapping
    # a changed copy is checked again, and made from an equal one it is equal
    assert c.replace() == c and c.replace(lookahead=4).lookahead == 4
    with pytest.raises(ValueError, match=r"lookahead must be an integer in \[0, 20\]"):
        c.replace(lookahead=21)
    vec = FluidGripVectorEnv(2, lookahead=2, sensor_noise=True, reward_weights={"valve": 0.0})
    assert vec.config == c and vec.core.sim.config is vec.config
    # pickled (worker processes, snapshots of whole envs) as its plain fields, made again
    import pickle

    assert pickle.loads(pickle.dumps(c)) == c
    # frozen, so hashable: equal configs hash alike (a cache may key on them)
    assert hash(c.replace()) == hash(c) and {c: 1}[vec.config] == 1
    # an EnvCore takes a config or the options, not both
    assert EnvCore(c).config is c
    with pytest.raises(TypeError, match="a config or options, not both"):
        EnvCore(c, lookahead=1)
