"""Success that means a good grasp, metrics on every episode end, the force limit of position
control, K_R of Q_e, and the Table III/IV entries within tolerance of the paper."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env
from fluidgrip_env.baselines.evaluate import evaluate, run_episode
from fluidgrip_env.metrics import paper_agreement
from fluidgrip_env.params import ControllerParams, GripperParams
from fluidgrip_env.policies import NoCoordination, PetriNetCoordination
from fluidgrip_env.scenarios import SCENARIOS

OBJECTS = range(20)  # reset seeds of the random objects
# the latest id's Table III/IV entries within tolerance (benchmarks/robustness.md)
LATEST_ENTRIES = 55


def _rollout(env, act, seed):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    k = 0
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs, k))
        k += 1
        if terminated or truncated:
            return info


@pytest.mark.parametrize("name", ["uniform", "zero", "minus", "plus", "bang-bang"])
def test_trivial_policies_do_not_succeed(name):
    env = gym.make(fluidgrip_env.LATEST, scenario="random")
    shape = env.action_space.shape
    act = {"uniform": lambda o, k: env.action_space.sample(),
           "zero": lambda o, k: np.zeros(shape, np.float32),
           "minus": lambda o, k: -np.ones(shape, np.float32),
           "plus": lambda o, k: np.ones(shape, np.float32),
           "bang-bang": lambda o, k: np.full(shape, 1.0 if k % 2 else -1.0, np.float32)}[name]
    wins = sum(_rollout(env, act, s)["is_success"] for s in OBJECTS)
    # the bound is 5 % of the objects: at most one of 20
    assert wins <= 1


@pytest.mark.parametrize("env_id", fluidgrip_env.ENV_IDS)
def test_petri_net_succeeds_on_most_random_objects(env_id):
    env = gym.make(env_id, scenario="random")
    policy = PetriNetCoordination(env)
    wins = sum(run_episode(env, policy, seed=s)[0]["is_success"] for s in OBJECTS)
    # benchmarks/yardsticks.md: 0.927 over 400 objects (v4: 0.895); 0.85 of 20 is the target
    assert wins >= 17


def test_the_return_ranks_the_policies_as_success_does():
    """v3: the release bonus pays for a good grasp only, so on the same random objects the
    Petri net (more successes) earns more than the plan, and both more than trivial policies."""
    env = gym.make(fluidgrip_env.LATEST, scenario="random")
    returns, wins = {}, {}
    for name, pol in (("petri-net", PetriNetCoordination(env)), ("plan", NoCoordination(env))):
        recs = [run_episode(env, pol, seed=s)[0] for s in OBJECTS]
        returns[name] = np.mean([r["return"] for r in recs])
        wins[name] = sum(r["is_success"] for r in recs)
    zero = np.mean([_rollout(env, lambda o, k: np.zeros(env.action_space.shape, np.float32),
                             s)["return"] for s in OBJECTS])
    assert wins["petri-net"] > wins["plan"]
    assert returns["petri-net"] > returns["plan"] > zero


def test_the_release_bonus_is_for_a_good_grasp_only():
    """Without coordination scenario 3 reaches 1, 3, 5 but keeps the planned torque for 14 of
    the 15 planned samples: no success, so no release bonus; the Petri net's good grasp earns
    it."""
    for policy, scenario, success in (("no-coordination", 3, False), ("petri-net", 3, True)):
        env = gym.make("FluidGrip-v4", scenario=SCENARIOS[scenario])
        pol = NoCoordination(env) if policy == "no-coordination" else PetriNetCoordination(env)
        obs, info = env.reset(seed=0)
        pol.reset(info)
        paid = 0.0
        while True:
            obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
            paid += info["reward_terms"]["release"]
            if term or trunc:
                break
        assert info["phases_complete"] and info["is_success"] is success
        assert paid == (5.0 if success else 0.0)


def test_success_needs_each_part():
    """A successful episode reached 1, 3, 5, held for the planned hold, released, and moved the
    object less than the bound; tightening any one bound turns it into a failure."""
    rec = evaluate(["petri-net"], [1])[0]
    assert rec["is_success"] and rec["phases_complete"] and rec["released"]
    env = gym.make(fluidgrip_env.LATEST, scenario=1)  # evaluate's env
    assert rec["held_samples"] >= env.unwrapped.hold_needed
    latest = fluidgrip_env.PARAMS[fluidgrip_env.LATEST]
    for metrics in ({"move_bound": rec["moved_cm"] * 0.01 * 0.5}, {"hold_tolerance": 1e-3}):
        p = replace(latest, metrics=replace(latest.metrics, **metrics))
        assert not evaluate(["petri-net"], [1], env_kwargs={"params": p})[0]["is_success"]


@pytest.mark.parametrize("steps", [30, 100])
def test_metrics_on_every_episode_end(steps):
    env = gym.make("FluidGrip-v4", scenario=1, max_episode_steps=steps)
    policy = NoCoordination(env)
    obs, _ = env.reset(seed=0)
    n = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        n += 1
        if terminated or truncated:
            break
    assert truncated and n == min(steps, env.unwrapped.k_max)  # the plan ends at k_max
    for key in ("is_success", "phases", "q_e", "n_uv", "n_up", "moved_cm", "held_samples"):
        assert key in info
    if steps == 30:  # the grasp has not been released yet
        assert not info["is_success"]


def test_vector_env_truncates_at_its_limit_with_metrics():
    envs = gym.make_vec("FluidGrip-v4", num_envs=2, max_episode_steps=30, scenario=1)
    envs.reset(seed=0)
    for _ in range(30):
        _, _, term, trunc, infos = envs.step(np.zeros(envs.action_space.shape, np.float32))
    assert trunc.all() and not term.any()
    assert infos["_is_success"].all() and "q_e" in infos


def test_position_control_in_contact_presses_with_at_most_the_limit():
    """Angle references far into the object, no torque reference: position control presses a
    touching finger to the force limit of hybrid control, not to what the pump can make."""
    def peak(limit):
        p = GripperParams(controller=replace(ControllerParams(), position_torque_limit=limit))
        env = gym.make("FluidGrip-v4", scenario=SCENARIOS[3], params=p)
        a = np.zeros(env.action_space.shape, np.float32)
        a[:env.unwrapped.Np] = 1.0  # phi_s = 90 deg, M_s = 0: position mode throughout
        env.reset(seed=0)
        for _ in range(env.unwrapped.k_max):
            env.step(a)
        u = env.unwrapped
        h = u.history()
        first = int(np.argmax(h["contact"].any(axis=1)))
        # from two samples after the first detection: the sample that detects the contact and
        # the next one still carry the pump's pulse from before it
        return np.max(h["m"][first + 2:] / u.m_grasp)

    bounded = peak(1.0)
    # the torque loop's tolerance is 15 % of the target (ControllerParams.torque_tolerance_rel)
    # plus one sample's overshoot of a pump pulse: 1.5 M_grasp at most
    assert bounded <= 1.5
    assert peak(0.0) > 2.0 * bounded  # without the limit the squeeze is far larger


def test_q_e_torque_weight_is_one_factor_read_from_the_paper():
    """In scenario 2 nothing is touched, so no-LC minus LC is exactly K_R^2 sum M_r^2 (eq. 19
    with one K_R for all joints), where the controller ignores M_s without contact (to v6; v7's
    guarded move closes a finger asked to press, so its angle terms differ)."""
    lc, nc = evaluate(["petri-net", "no-coordination"], [2], env_id="FluidGrip-v6")
    env = gym.make("FluidGrip-v6", scenario=2)  # evaluate's env
    u = env.unwrapped
    k_r = u.params.metrics.k_r(u.m_grasp)
    assert k_r == pytest.approx(1.0 / (2.0 * u.m_grasp.max()))
    expected = k_r ** 2 * float(np.sum(u.plan.torque ** 2))
    # the plan's M_r reach the controller through the float32 action: each to 2^-24 of the
    # largest, so each squared term to 2^-23 (1.2e-7); the sums themselves are double
    assert nc["q_e"] - lc["q_e"] == pytest.approx(expected, rel=2.0 ** -23)


@pytest.mark.parametrize("env_id", fluidgrip_env.ENV_IDS)
def test_entries_within_tolerance_of_the_paper(env_id):
    records = evaluate(["petri-net", "no-coordination"], range(1, 7), env_id=env_id)
    within, total = paper_agreement(records)
    assert total == 72
    # 43 for both ids (docs/calibration.md, appendix §2); the target is 60
    assert within >= 43


def test_the_fit_search_space_holds_the_defaults():
    """scripts/fit_controller.py starts from the defaults (and 0.9.0's pulsed loop) and reports
    them as references: their trial values must lie in its ranges, and the defaults' rebuild
    GripperParams() exactly."""
    import importlib

    fit = importlib.import_module("scripts.fit_controller")
    d = fit.defaults()
    assert fit.params_of(d) == GripperParams()
    for start in (d, fit.pulsed()):  # the trials every search starts from
        for name, _, _, lo, hi, _ in fit.SPACE:
            assert lo <= start[name] <= hi, name
    moved = fit.params_of({**d, "flow_gain": 0.9, "detection_scale": 2.0})
    assert moved.controller.flow_gain == 0.9
    assert moved.detection.on_torque == tuple(2.0 * v for v in GripperParams().detection.on_torque)
    # --sample-time: another t_a with the RK4 step kept, and a study of its own
    slow = fit.params_of(d, 0.1)
    assert slow.sim.sample_time == 0.1 and slow.sim.step == GripperParams().sim.step
    names = {fit.Search().study_name(), fit.Search(sample_time=0.1).study_name(),
             fit.Search(success_objects=40).study_name()}
    assert fit.Search().study_name() == "fit_controller_pareto" and len(names) == 3


@pytest.mark.parametrize("old", ["FluidGrip-v0", "FluidGrip-v1", "FluidGrip-v2", "FluidGrip-v3"])
def test_retired_versions_name_the_current_one(old):
    with pytest.raises(gym.error.DeprecatedEnv, match=fluidgrip_env.LATEST):
        gym.make(old)


def _paper_records():
    """Records that are the paper's Tables III/IV themselves."""
    from fluidgrip_env.metrics import LC, NC, paper_row

    out = []
    for pol in (LC, NC):
        for s in range(1, 7):
            p = paper_row(pol, s)
            out.append({"policy": pol, "scenario": s, "phases": list(p["phases"]),
                        "n_up": p["n_up"], "n_uv": p["n_uv"], "dx_cm": p["dx"],
                        "dy_cm": p["dy"], "q_e": p["Q_e"]})
    return out


def test_the_paper_meets_every_yardstick_and_one_miss_counts_once():
    from fluidgrip_env.metrics import yardsticks

    y = yardsticks(_paper_records())
    assert y.kinds == {"phases": (10, 10), "Q_e": (12, 12), "n_uV": (12, 12),
                       "n_uP": (12, 12), "dx": (12, 12), "dy": (10, 10)}
    assert y.s2 == (6, 6) and y.dy_offset_cm == 0.0
    assert all(a == b for a, b in y.n_uv_ratios.values())
    recs = _paper_records()
    recs[1]["n_uv"] *= 3  # S2 with coordination: 120 against 40, outside the factor of 2
    recs[7]["dy_cm"] += 0.5  # S2 without: never touches, so Δy is not counted
    y = yardsticks(recs)
    assert y.kinds["n_uV"] == (11, 12) and y.s2 == (5, 6) and y.kinds["dy"] == (10, 10)
    assert yardsticks(recs[:-1]) is None  # S6 without coordination missing


def test_the_kinds_add_up_to_the_entries(paper_runs):
    from fluidgrip_env.metrics import paper_comparison, yardsticks

    recs = list(paper_runs.values())
    y = yardsticks(recs)
    # the kinds leave out the phases of no-LC S5/S6 and the Δy of S2, both policies
    left_out = sum(paper_comparison(paper_runs[(p, s)])[k]["within"]
                   for p, s, k in (("no-coordination", 5, "phases"),
                                   ("no-coordination", 6, "phases"),
                                   ("petri-net", 2, "dy"), ("no-coordination", 2, "dy")))
    assert sum(w for w, _ in y.kinds.values()) + left_out == paper_agreement(recs)[0]


@pytest.fixture(scope="module")
def v6_runs():
    return {(r["policy"], r["scenario"]): r for r in evaluate(
        ["petri-net", "no-coordination"], range(1, 7), env_id="FluidGrip-v6")}


def test_v6_meets_the_yardsticks_per_kind(v6_runs):
    """Issue 31's yardsticks on FluidGrip-v6, noise-free: the targets it reaches, and a floor
    at its count for the two it does not (docs/calibration.md, appendix §2, lists the structures
    tried for them). The controller issue retired them where they conflict with its own."""
    from fluidgrip_env.metrics import yardsticks

    recs = list(v6_runs.values())
    y = yardsticks(recs)
    assert paper_agreement(recs)[0] >= 60  # the target over all 72
    assert y.kinds["phases"] == (10, 10)
    assert y.kinds["n_uV"][0] >= 10 and y.kinds["n_uP"][0] >= 10
    # each scenario's n_uV with LC over without: within ±0.1 of the paper's ratio
    for s, (ours, paper) in y.n_uv_ratios.items():
        assert abs(ours - paper) <= 0.1, (s, ours, paper)
    # out of reach (targets 12 of 12, and 7 of 10 with the mean within 0.2 cm): S2's Q_e with
    # LC, and LC's Δy under the posture hold
    assert y.kinds["Q_e"][0] >= 11
    assert y.kinds["dy"][0] >= 5


def test_the_latest_id_meets_the_yardsticks_per_kind(paper_runs):
    """The controller issue's paper yardsticks on the latest id, noise-free: every phase and
    valve count within tolerance, the pump's all but one, every hard claim; the entries at
    their floor of today (the target, 60, is out of reach under the region's priority: Δy,
    docs/model.md §2)."""
    from fluidgrip_env.metrics import hard_claims_hold, yardsticks

    recs = list(paper_runs.values())
    y = yardsticks(recs)
    assert hard_claims_hold(recs)
    assert paper_agreement(recs)[0] >= LATEST_ENTRIES
    assert y.kinds["phases"] == (10, 10) and y.kinds["n_uV"] == (12, 12)
    assert y.kinds["n_uP"][0] >= 11 and y.kinds["dx"][0] >= 11


def test_scenario_2_is_the_position_loop_alone(v6_runs):
    """S2 (no object in reach): both policies send the plan's angles, so they open the same
    valves and reverse the pump alike, as the paper's S2 (40 and 13 for both); the counts lie
    within its factor of 2. Q_e without LC is within it too; with LC it is not (docs/calibration.md,
    appendix §2: the one-sample valve quantum at small references). On v6: v7's guarded move
    closes the plan's fingers one tolerance ahead once M_r presses."""
    from fluidgrip_env.metrics import paper_comparison

    lc, nc = v6_runs[("petri-net", 2)], v6_runs[("no-coordination", 2)]
    for r in (lc, nc):  # nothing touched: phase 1 only, the object where it was
        assert r["phases"] == [1] and r["dx_cm"] == r["dy_cm"] == 0.0, r["policy"]
    assert (lc["n_uv"], lc["n_up"]) == (nc["n_uv"], nc["n_up"])
    assert lc["q_e_angle"] == nc["q_e_angle"] and lc["q_e_torque"] == 0.0
    for r in (lc, nc):
        c = paper_comparison(r)
        assert c["n_uv"]["within"] and c["n_up"]["within"], r["policy"]
    assert paper_comparison(nc)["Q_e"]["within"]
