"""The paper's qualitative findings, from the simulation of the six Table II scenarios."""

import pytest

from fluidgrip_env.metrics import claims

COMPLETE = {1, 3, 5}


def phases(runs, pol, s):
    return set(runs[(pol, s)]["phases"])


def test_every_hard_claim_of_the_paper_holds(paper_runs):
    """The claims as `fluidgrip evaluate` judges them (metrics.claims), from one definition."""
    judged = claims(list(paper_runs.values()))
    assert len(judged) == 6 and sum(c.hard for c in judged) == 4
    for c in judged:
        if c.hard:
            assert c.holds, f"{c.text}: {c.detail}"


def test_the_claims_are_judged_on_the_records(paper_runs):
    """A claim turns when its records do: each hard claim fails on a doctored record."""
    recs = {k: dict(v) for k, v in paper_runs.items()}
    recs[("petri-net", 5)]["phases"] = [1, 3, 5]           # no waiting in phase 2
    recs[("no-coordination", 4)]["phases"] = [1, 3]        # incomplete without LC
    recs[("petri-net", 2)]["phases"] = [1, 3]              # a false grasp out of reach
    recs[("petri-net", 6)]["n_uv"] = recs[("no-coordination", 6)]["n_uv"] + 1
    assert not any(c.holds for c in claims(list(recs.values())) if c.hard)


@pytest.mark.parametrize("s", [1, 3, 4, 5, 6])
def test_coordination_grasps_well(paper_runs, s):
    assert COMPLETE <= phases(paper_runs, "petri-net", s)
    assert paper_runs[("petri-net", s)]["is_success"]


@pytest.mark.parametrize("s", [1, 3, 5, 6])
def test_coordination_moves_the_object_less(paper_runs, s):
    """The text's claim where the tables agree with it: in S4 the paper's own Table III/IV
    has LC moving the object more (Δy 0.63 against 0.58), and so does v7 (docs/model.md)."""
    lc, nc = paper_runs[("petri-net", s)], paper_runs[("no-coordination", s)]
    assert lc["dx_cm"] + lc["dy_cm"] < nc["dx_cm"] + nc["dy_cm"]


@pytest.mark.parametrize("env_id", ["FluidGrip-v4", "FluidGrip-v5"])
def test_early_finger_pushes_less_with_coordination_in_scenario_5(env_id):
    """The thumb touches first; with LC it waits with M_hold instead of replaying the planned
    grasp torque alone. (Scenario 6 is reported, not asserted: see docs/model.md.) The paper
    halves the push; v4 keeps 0.56 of it, v5 0.80 (docs/calibration.md, appendix §2)."""
    from fluidgrip_env.baselines.evaluate import evaluate

    lc, nc = evaluate(["petri-net", "no-coordination"], [5], env_id=env_id)
    assert lc["push_impulse_ns"] < nc["push_impulse_ns"]


@pytest.fixture(scope="module")
def v6_runs():
    from fluidgrip_env.baselines.evaluate import evaluate

    return {(r["policy"], r["scenario"]): r for r in evaluate(
        ["petri-net", "no-coordination"], range(1, 7), env_id="FluidGrip-v6")}


@pytest.mark.parametrize("s", [1, 3, 4, 5, 6])
def test_push_before_the_first_detection_is_the_same_for_both_baselines(v6_runs, s):
    """Where the controller ignores M_s without contact (to v6), until a contact is detected
    both baselines send the plan's angles, so the impulse given until then is one and the same
    episode prefix (bit for bit); after it coordination can only add to or stop the push. In
    scenario 6 this prefix is about half of the uncoordinated total, which is why the halving
    claim of the issue cannot hold there (docs/calibration.md, appendix §4)."""
    lc, nc = v6_runs[("petri-net", s)], v6_runs[("no-coordination", s)]
    assert lc["push_undetected_ns"] == nc["push_undetected_ns"]
    assert 0.0 <= lc["push_undetected_ns"] <= lc["push_impulse_ns"]
    assert nc["push_undetected_ns"] <= nc["push_impulse_ns"]
    if s in (5, 6):  # one finger first: its contact starts inside the sample of detection
        assert lc["push_undetected_ns"] > 0.0
    else:  # symmetric objects: both fingers touch in the same sample, nothing is pushed alone
        assert lc["push_impulse_ns"] == nc["push_impulse_ns"] == 0.0


@pytest.mark.parametrize("s", [5, 6])
def test_the_plans_press_pushes_more_before_the_first_detection(paper_runs, s):
    """v7's guarded move: the plan's M_r presses from the planned contact on, so its fingers
    close ahead of phi_r and the early finger pushes the object more before the first contact
    is detected than the Petri net's, which presses only once in contact."""
    lc, nc = paper_runs[("petri-net", s)], paper_runs[("no-coordination", s)]
    assert 0.0 < lc["push_undetected_ns"] <= nc["push_undetected_ns"]


def test_no_nan_and_finite_metrics(paper_runs):
    import math

    for r in paper_runs.values():
        for k in ("q_e", "n_up", "n_uv", "dx_cm", "dy_cm", "push_impulse_ns", "return"):
            assert math.isfinite(r[k])
        assert "failure" not in r
