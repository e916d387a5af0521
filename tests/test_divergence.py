"""Divergence and the physical bounds: a state past one is never handed out; the contact's step
adapts to the object, so the accepted object ranges integrate; failures are failures in every
table."""

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.baselines.benchmark import aggregate, flatten
from fluidgrip_env.baselines.cli import main
from fluidgrip_env.baselines.evaluate import make_env, run_episode
from fluidgrip_env.diagnostics import measure
from fluidgrip_env.params import GripperParams, ObjectParams, SimParams
from fluidgrip_env.plant.packing import object_array
from fluidgrip_env.policies import NoCoordination
from fluidgrip_env.scenarios import RANDOM_RANGES, SCENARIOS
from fluidgrip_env.simulation.sample import substep_factor


def _plan_episode(env):
    """The plan's actions until the episode ends; returns every step's (obs, reward, info)."""
    obs, info = env.reset(seed=0)
    pol = NoCoordination(env)
    steps = []
    while True:
        a, _ = pol.predict(obs)
        obs, r, term, trunc, info = env.step(a)
        steps.append((obs, r, term, info, measure(env)))
        if term or trunc:
            return steps


@pytest.mark.parametrize("field,value,text,key,bound", [
    # each bound tightened below what the plan's episode in scenario 1 reaches at the sample
    # ends (1.28 bar, 1.56 rad/s, 7 % of the radius)
    ("pressure_bound", 1.0e5, "pressure_bound", "p_max", 1.0e5),
    ("joint_speed_bound", 1.0, "joint_speed_bound", "omega_max", 1.0),
    ("penetration_bound", 0.02, "penetration_bound", "penetration_rel", 0.02),
])
def test_a_bound_passed_ends_the_episode_with_the_last_state_within_it(field, value, text, key,
                                                                       bound):
    p = replace(GripperParams(), sim=replace(SimParams(), **{field: value}))
    env = FluidGripEnv(scenario=1, params=p)
    steps = _plan_episode(env)
    obs, r, term, info, m = steps[-1]
    assert term and text in info["failure"]
    assert r == 0.0 and all(v == 0.0 for v in info["reward_terms"].values())
    assert env.observation_space.contains(obs)
    # the state handed out (rolled back) is within the bound; the chamber pressures of the
    # failed sample are not part of it, so the pressure case checks the last accepted step
    last = steps[-2][4] if key == "p_max" else m
    assert last[key] <= bound
    assert all(s[4][key] <= bound for s in steps[:-1])


def test_a_crushed_object_fails_instead_of_passing_through_the_finger():
    env = FluidGripEnv(scenario=replace(SCENARIOS[3], stiffness=10.0))
    steps = _plan_episode(env)
    _, r, term, info, m = steps[-1]
    assert term and "crushed" in info["failure"] and not info["is_success"]
    assert m["penetration_rel"] <= 1.0  # the contact model's domain: pad short of the axis


def test_the_stiffest_accepted_object_integrates_within_every_bound():
    """The fixed step diverged here within one sample (1e14 rad/s, 6e10 Pa) after handing out a
    finite reward of -2.8e9."""
    env = FluidGripEnv(scenario=replace(SCENARIOS[3], stiffness=1e5))
    env.reset(seed=0)
    sim = env.params.sim
    for _ in range(env.k_max):
        obs, r, term, trunc, info = env.step(np.ones(env.action_space.shape, np.float32))
        m = measure(env)
        assert not term, info.get("failure")
        assert m["omega_max"] <= sim.joint_speed_bound and m["p_max"] <= sim.pressure_bound
        assert np.isfinite(r) and r > -100.0  # a reward of the physics, not of an explosion
        if trunc:
            break
    assert trunc


def test_the_step_adapts_only_beyond_the_papers_objects():
    """f = 1 for the Table II objects and every corner of the random ranges, so their results
    are those of the fixed step; the stiff, damped, light corner of ObjectParams takes more."""
    env = FluidGripEnv()
    J, S = env.packed.joint, env.packed.scalar
    ncl = env.params.sim.substeps_clear
    r = RANDOM_RANGES
    objects = [o for o in SCENARIOS.values()] + [
        ObjectParams(mass=m, stiffness=k) for m in r["mass"] for k in r["stiffness"]]
    assert all(substep_factor(J, S, object_array(o), ncl) == 1 for o in objects)
    worst = ObjectParams(mass=1e-3, stiffness=1e5, damping=50.0)
    assert substep_factor(J, S, object_array(worst), ncl) > 10


def test_failed_episodes_are_failures_in_benchmark_rows_and_outside_the_means():
    env = FluidGripEnv(scenario=replace(SCENARIOS[3], stiffness=10.0))
    rec, _ = run_episode(env, NoCoordination(env), seed=0)
    assert "failure" in rec and rec["k"] < env.k_max
    rec.update(policy="no-coordination", scenario="custom")
    ok_env = make_env(1)
    good, _ = run_episode(ok_env, NoCoordination(ok_env), seed=0)
    good.update(policy="no-coordination", scenario=1)
    rows = [flatten(good, "plan", "plan", "x"), flatten(rec, "plan", "plan", "x")]
    assert rows[1]["failed"] == 1.0 and rows[1]["success"] == 0.0 and np.isnan(rows[1]["q_e"])
    (summary,) = aggregate(rows)
    assert summary["q_e"] == good["q_e"]  # the mean of the one episode that did not fail
    assert summary["failed"] == 0.5 and summary["success"] == 0.5 * good["is_success"]


@pytest.mark.slow
def test_a_sweep_records_failures_as_failed_and_leaves_them_out_of_its_means(tmp_path, capsys):
    from fluidgrip_env.baselines.sweep import read_results

    out = tmp_path / "sw"
    # FluidGrip-v4's fingers crush a 10 N/m object: the failure this test needs
    assert main(["sweep", "--env", "FluidGrip-v4", "--radius-cm", "1.5", "--x-cm", "0",
                 "--stiffness", "10,1000", "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    rows = {(r["policy"], r["stiffness"]): r for r in read_results(str(out))}
    for pol in ("petri-net", "no-coordination"):
        assert rows[(pol, 10.0)]["status"] == "failed"
        assert "crushed" in rows[(pol, 10.0)]["failure"] and rows[(pol, 10.0)]["q_e"] is None
        assert rows[(pol, 1000.0)]["status"] == "ok"
        assert f"{pol}: success" in text and "over 1 cells" in text
    assert text.count("1 failed") == 2


def test_the_cli_table_names_a_failed_episode(capsys):
    # a custom soft object through evaluate: the row says FAILED, with the bound
    from fluidgrip_env.baselines import cli

    records = [{"policy": "petri-net", "scenario": "custom", "k": 9,
                "failure": "a finger pad passed SimParams.penetration_bound"}]
    text = cli.format_tables(records)
    assert "FAILED at k = 9: a finger pad passed SimParams.penetration_bound" in text
