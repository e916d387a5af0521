"""scripts/profile_step.py reads callgrind's files as callgrind writes them."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ps = importlib.import_module("scripts.profile_step")

# callgrind's compressed names: a function is named in full once, then by its number alone
CALLGRIND = """events: Ir
fn=(1) closed_loop_sample
0 10
cfn=(2) fluidgrip_env::plant::integrator::integrate_sample[abi:v1]
calls=3 0
0 900
cfn=(3) control
calls=1 0
0 40
fn=(4) closed_loop_sample'2
cfn=(2)
calls=2 0
0 600
"""


def test_the_calls_of_a_function_are_summed_over_its_callers(tmp_path):
    f = tmp_path / "cg.out"
    f.write_text(CALLGRIND)
    # the second caller names the callee by its number only, and `control` does not count
    assert ps._calls(str(f), ps.PLANT) == 5
    assert ps._calls(str(f), "control") == 1


def test_a_function_cost_is_the_sum_over_the_names_that_hold_it():
    costs = {"a.c:integrator::integrate_sample[abi:v1]": 7,
             "a.c:integrator::integrate_sample[abi:v2]": 5, "b.c:control": 3}
    assert ps._one(costs, ps.PLANT) == 12


def test_a_sample_s_path_is_read_from_its_evaluations():
    ncl, nsub = 23, 32
    for r in (0, 1):
        for c in (0, 1):
            for s in (0, 1):
                if r or c or s:
                    e = r + c * (4 * ncl + 1) + s * (4 * nsub + 1)
                    assert ps._decode(e, ncl, nsub) == (r, c, s)
    with pytest.raises(RuntimeError, match="no unique path"):
        ps._decode(50, ncl, nsub)


def test_the_evaluations_replay_the_env_s_samples_bit_for_bit():
    import numpy as np

    from fluidgrip_env import FluidGripEnv
    from fluidgrip_env.policies import PetriNetCoordination

    env = FluidGripEnv(scenario=1)
    policy = PetriNetCoordination(env)
    obs, _ = env.reset(seed=0)
    acts = []
    for _ in range(env.k_max):
        a, _ = policy.predict(obs)
        acts.append(np.asarray(a, np.float32))
        obs, _, te, tr, _ = env.step(a)
        if te or tr:
            break
    # it raises where a replayed sample differs from the env's
    r = ps.evaluations("1", [acts], [0])
    assert sum(r["paths"].values()) == pytest.approx(1.0, abs=1e-12)  # shares of the steps
    # the episode starts at rest and closes clear of the stops
    assert r["paths"]["rest"] > 0 and r["paths"]["clear"] > 0
    assert r["floor_per_step"] < r["evaluations_per_step"]
