"""The registered ids (fluidgrip_env.versions): each runs with its own parameters, FluidGrip-v4
stays the defaults, and FluidGrip-v5 and v6 keep the paper's claims under the documented sensor
noise (issue 31's noise statistics, on a small seed set)."""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env
from fluidgrip_env import metrics
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.params import GripperParams
from fluidgrip_env.versions import (
    CHANGES,
    PARAMS,
    V5_CHANGES,
    episode_steps,
    params_of,
    with_changes,
)

POLICIES = ("petri-net", "no-coordination")


def test_each_id_runs_with_its_parameters():
    assert fluidgrip_env.LATEST == "FluidGrip-v7" == fluidgrip_env.ENV_IDS[-1]
    assert tuple(CHANGES) == fluidgrip_env.ENV_IDS
    # v4 is registered as before: no kwargs, the defaults
    assert gym.spec("FluidGrip-v4").kwargs == {}
    assert PARAMS["FluidGrip-v4"] == GripperParams()
    assert gym.spec("FluidGrip-v5").kwargs == {"params": PARAMS["FluidGrip-v5"]}
    assert gym.spec("FluidGrip-v6").kwargs == {"params": PARAMS["FluidGrip-v6"]}
    assert gym.spec("FluidGrip-v7").kwargs == {"params": PARAMS["FluidGrip-v7"]}
    # the TimeLimit is the plan's 3.5 s in samples: 70 of 50 ms (v4, v5), 35 of 0.1 s (v6, v7)
    assert [gym.spec(i).max_episode_steps for i in fluidgrip_env.ENV_IDS] == [70, 70, 35, 35]
    for env_id in fluidgrip_env.ENV_IDS:
        env = gym.make(env_id)
        assert env.unwrapped.params == PARAMS[env_id]
        env.close()
        vec = gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point")
        assert vec.core.params == PARAMS[env_id]
        vec.close()
    for v in (PARAMS["FluidGrip-v5"], PARAMS["FluidGrip-v6"], PARAMS["FluidGrip-v7"]):
        assert v.plan.hold == ("torque", "posture") and v.detection.blank_open_valve
    # v7 is v6's plant and sample with the controller's structure and gains and Table I's
    # phase-2 press changed
    v6, v7 = PARAMS["FluidGrip-v6"], PARAMS["FluidGrip-v7"]
    assert dataclasses.replace(v7, controller=v6.controller, metrics=v6.metrics,
                               fingers=v6.fingers) == v6
    assert [j.hold_torque for f in v7.fingers for j in f.joints] == [0.01, 0.00375] * 2
    assert all(dataclasses.replace(j7, hold_torque=j6.hold_torque) == j6
               for f7, f6 in zip(v7.fingers, v6.fingers, strict=True)
               for j7, j6 in zip(f7.joints, f6.joints, strict=True))
    assert v7.controller.bumpless_hold and v7.controller.valve_min_duty < 1.0
    # v6 keeps v5's integration step (RK4 at t_a / substeps), only the sample is longer
    v5, v6 = PARAMS["FluidGrip-v5"].sim, PARAMS["FluidGrip-v6"].sim
    assert v6.sample_time == 2 * v5.sample_time
    assert v6.sample_time / v6.substeps == v5.sample_time / v5.substeps
    # a user's params replace the id's, as any registration kwarg
    env = gym.make("FluidGrip-v5", params=GripperParams())
    assert env.unwrapped.params == GripperParams()


def test_params_of_another_sample_time_get_their_own_time_limit():
    # v4's params on the latest id: evaluate's TimeLimit is their plan's 70 samples, not the
    # id's 35, so the episodes are v4's to the bit
    assert PARAMS[fluidgrip_env.LATEST].sim.sample_time != PARAMS["FluidGrip-v4"].sim.sample_time
    got = evaluate(POLICIES, [1, 5], env_kwargs={"params": PARAMS["FluidGrip-v4"]})
    want = evaluate(POLICIES, [1, 5], env_id="FluidGrip-v4")
    assert [(r["q_e"], r["n_uv"], r["is_success"]) for r in got] == \
        [(r["q_e"], r["n_uv"], r["is_success"]) for r in want]
    # params that are not GripperParams are the env's to refuse, in its one line
    from fluidgrip_env.versions import with_time_limit
    assert with_time_limit({"params": {"sim": 1}}) == {"params": {"sim": 1}}
    with pytest.raises(TypeError, match=r"^params must be a GripperParams, got dict"):
        evaluate(POLICIES[:1], [1], env_kwargs={"params": {"sim": 1}})
    # the vector env built directly ends with its own plan
    from fluidgrip_env.envs.vector import FluidGripVectorEnv
    for env_id in fluidgrip_env.ENV_IDS:
        vec = FluidGripVectorEnv(2, params=PARAMS[env_id])
        assert vec.max_episode_steps == episode_steps(PARAMS[env_id]) == vec.core.k_max


def test_the_changes_are_named_and_checked():
    p = with_changes({"controller.flow_gain": 0.5, "plan.hold": ["torque", "posture"]})
    assert p.controller.flow_gain == 0.5 and p.plan.hold == ("torque", "posture")
    assert dataclasses.replace(p, controller=GripperParams().controller,
                               plan=GripperParams().plan) == GripperParams()
    assert with_changes(V5_CHANGES) == PARAMS["FluidGrip-v5"]
    assert all(with_changes(c) == PARAMS[i] for i, c in CHANGES.items())
    for bad in ("controller.no_such_gain", "nogroup.flow_gain", "flow_gain", "fingers.x"):
        with pytest.raises(ValueError, match=r"must name 'group.field' of GripperParams"):
            with_changes({bad: 1.0})
    # a value out of range is refused by the parameter's own check
    with pytest.raises(ValueError, match=r"ControllerParams.position_integral_gain"):
        with_changes({"controller.position_integral_gain": -1.0})
    with pytest.raises(ValueError,
                       match=r"env id must be one of FluidGrip-v4, FluidGrip-v5, FluidGrip-v6, "
                             r"FluidGrip-v7"):
        params_of("FluidGrip-v9")


def test_evaluate_and_the_cli_take_the_env_id(capsys):
    from fluidgrip_env.baselines.cli import main

    v4 = evaluate(["petri-net"], [1], env_id="FluidGrip-v4")[0]
    latest = evaluate(["petri-net"], [1])[0]
    assert v4["n_uv"] != latest["n_uv"]  # the ids differ in their valve counts (docs/model.md)
    assert main(["evaluate", "--env", "FluidGrip-v4", "--scenario", "1", "--policy",
                 "petri-net", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_uv"] == v4["n_uv"]
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--env", "FluidGrip-v9"])
    assert exc.value.code == 2
    assert "--env: invalid choice: 'FluidGrip-v9'" in capsys.readouterr().err


def _noisy_runs(seeds, env_id):
    """Per seed: whether the phase claims hold, ΔQ_e and Δn_uV (with minus without LC) per
    scenario, under the documented sensor noise (0.1°, 200 Pa)."""
    out = []
    for s in seeds:
        recs = evaluate(POLICIES, range(1, 7), seed=s, env_id=env_id,
                        env_kwargs={"sensor_noise": True})
        by = {(r["policy"], r["scenario"]): r for r in recs}
        out.append((metrics.hard_claims_hold(recs, phases_only=True),
                    [by[(POLICIES[0], k)]["q_e"] - by[(POLICIES[1], k)]["q_e"]
                     for k in range(1, 7)],
                    [by[(POLICIES[0], k)]["n_uv"] - by[(POLICIES[1], k)]["n_uv"]
                     for k in range(1, 7)]))
    return out


@pytest.mark.parametrize("env_id", ["FluidGrip-v5", "FluidGrip-v6", "FluidGrip-v7"])
def test_the_claims_hold_under_sensor_noise(env_id):
    """Issue 31's noise statistics on seeds 0-9 (benchmarks/candidates has 6-25)."""
    runs = _noisy_runs(range(10), env_id)
    phases = sum(r[0] for r in runs)
    dq = np.array([r[1] for r in runs])
    duv = np.array([r[2] for r in runs])
    # the phase claims on at least 19 of 20 seeds: here at most one of 10 may fail
    assert phases >= 9
    # "LC lowers Q_e" where the paper's own margin is >= 5 % (S1, S3, S4, S5): the mean and
    # its paired 95 % CI (t with 9 degrees of freedom) below zero
    half = 2.262 * dq.std(axis=0, ddof=1) / np.sqrt(len(dq))
    for s in (0, 2, 3, 4):
        assert dq[:, s].mean() + half[s] < 0.0, f"S{s + 1}"
    # "LC never raises n_uV" in every scenario's mean
    assert (duv.mean(axis=0) <= 0.0).all()


def test_gymnasiums_out_of_date_warning_is_one_plain_line(capsys):
    from fluidgrip_env.baselines.cli import _one_line_warning

    with pytest.warns(DeprecationWarning) as seen:
        gym.make("FluidGrip-v4").close()
    message = next(str(w.message) for w in seen if "out of date" in str(w.message))
    _one_line_warning(message, DeprecationWarning, "", 0)
    err = capsys.readouterr().err
    assert err == ("warning: The environment FluidGrip-v4 is out of date. You should consider "
                   "upgrading to version `v7`.\n")


def test_the_suite_hides_only_the_advice_to_upgrade_the_older_ids():
    # pyproject's filterwarnings: an older id made on purpose warns the user, not the suite
    import warnings

    import gymnasium as gym

    with warnings.catch_warnings(record=True) as seen:  # keeps the suite's filters
        gym.make("FluidGrip-v4").close()
        warnings.warn("a warning a user should act on", UserWarning, stacklevel=1)
    assert [str(w.message) for w in seen] == ["a warning a user should act on"]
