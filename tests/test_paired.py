"""Paired verdicts (baselines/paired.py) and the privileged ceiling (baselines/ceiling.py)."""

from __future__ import annotations

import math

import pytest

from fluidgrip_env.baselines.ceiling import RUNS, object_runs, summarise
from fluidgrip_env.baselines.paired import (
    compare,
    mcnemar,
    paired_ci,
    sign_flip_test,
    verdict,
)
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.versions import LATEST


def test_mcnemar_counts_the_discordant_objects_and_tests_them_exactly():
    own = [1.0] * 10 + [0.0] * 5 + [1.0] * 5
    ref = [0.0] * 10 + [0.0] * 5 + [1.0] * 5
    t = mcnemar(own, ref)
    assert (t["only"], t["only_reference"]) == (10, 0)
    assert t["p"] == pytest.approx(2 * 0.5 ** 10)  # two-sided binomial, 10 of 10 discordant
    assert verdict(t) == "beats"
    assert verdict(mcnemar(ref, own)) == "loses to"
    # 6 against 4 discordant objects: p = 0.75, no verdict
    t = mcnemar([1.0] * 6 + [0.0] * 4, [0.0] * 6 + [1.0] * 4)
    assert t["p"] == pytest.approx(0.75390625) and verdict(t).startswith("no significant")
    assert mcnemar([1.0, 0.0], [1.0, 0.0])["p"] == 1.0  # nothing discordant


def test_the_paired_interval_is_over_the_differences_where_both_ran():
    from scipy.stats import t

    mean, lo, hi, n = paired_ci([2.0, 4.0, 6.0, float("nan")], [1.0, 2.0, 3.0, 1.0])
    assert n == 3 and mean == pytest.approx(2.0)
    half = t.ppf(0.975, 2) * 1.0 / math.sqrt(3)  # differences 1, 2, 3: sd 1
    assert (lo, hi) == pytest.approx((2.0 - half, 2.0 + half))


def _row(group, member, obj, success, q_e=1.0):
    return {"group": group, "member": member, "set": "heldout", "object": obj,
            "success": float(success), "q_e": q_e, "movement_cm": 0.1, "n_uv": 10.0}


def test_compare_pairs_each_member_and_the_pool_with_the_reference_on_the_same_objects():
    rows = [_row("petri-net", "petri-net", i, i < 5, q_e=2.0) for i in range(10)]
    rows += [_row("ppo", "seed0", i, True, q_e=1.0) for i in range(10)]
    rows += [_row("ppo", "seed1", i, i < 4, q_e=float("nan") if i == 9 else 3.0)
             for i in range(10)]
    rows += [_row("ppo", "seed1", 0, True) | {"set": "paper"}]  # another set: not paired
    got = {r["member"]: r for r in compare(rows)}
    assert list(got) == ["seed0", "seed1", "pooled"]
    assert (got["seed0"]["only"], got["seed0"]["only_reference"]) == (5, 0)
    assert (got["seed1"]["only"], got["seed1"]["only_reference"]) == (0, 1)
    # pooled per object: objects 0-3 both seeds and the Petri net, object 4 one seed of two
    # against the Petri net's success (below), objects 5-9 one of two against its failure
    assert (got["pooled"]["only"], got["pooled"]["only_reference"]) == (5, 1)
    assert got["pooled"]["objects"] == 10  # objects, not seeds x objects
    assert got["seed0"]["d_q_e"] == pytest.approx(-1.0)
    # the failed episode (NaN) leaves its pair out of the difference
    assert got["seed1"]["d_q_e"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="an object that petri-net did not run"):
        compare([r for r in rows if not (r["group"] == "petri-net" and r["object"] == 3)])
    with pytest.raises(ValueError, match="no 'petri-net' episodes"):
        compare([r for r in rows if r["group"] != "petri-net"])


def test_copies_of_one_model_as_seeds_add_no_evidence_to_the_pool():
    ref = [_row("petri-net", "petri-net", i, i % 3 != 0) for i in range(30)]
    model = [i % 2 == 0 for i in range(30)]
    one = compare(ref + [_row("ppo", "seed0", i, s) for i, s in enumerate(model)])
    three = compare(ref + [_row("ppo", f"seed{k}", i, s) for k in range(3)
                           for i, s in enumerate(model)])
    pooled = next(r for r in three if r["member"] == "pooled")
    assert pooled["objects"] == 30
    assert (pooled["only"], pooled["only_reference"]) == (one[0]["only"], one[0]["only_reference"])
    # the exact null sum of +-1 over the discordant objects is McNemar's binomial (float sums)
    assert pooled["p"] == pytest.approx(one[0]["p"], rel=1e-12)
    assert all(r["p"] == pytest.approx(one[0]["p"], rel=1e-12) for r in three)


def test_the_sign_flip_test_is_exact_against_enumerating_every_flip():
    import itertools

    own = [1.0, 0.5, 0.5, 0.0, 1.0, 0.5, 1.0]  # two members
    ref = [0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0]
    d = [2 * (a - b) for a, b in zip(own, ref, strict=True)]
    observed = abs(sum(d))
    flips = list(itertools.product((1, -1), repeat=len(d)))
    p = sum(abs(sum(s * x for s, x in zip(f, d, strict=True))) >= observed
            for f in flips) / len(flips)
    t = sign_flip_test(own, ref, 2)
    assert t["p"] == pytest.approx(p, rel=1e-12)
    assert (t["only"], t["only_reference"]) == (4, 2)
    with pytest.raises(ValueError, match="fraction of 2 members"):
        sign_flip_test([0.3], [0.0], 2)


def test_a_pooled_verdict_follows_the_sum_of_the_differences_not_the_object_counts():
    # 26 objects every one of 6 seeds grasps and the reference misses, 26 that one seed of 6
    # misses and the reference grasps: as many objects each way, a mean difference of
    # +26 (1 - 1/6) / 52 > 0, and p far below 0.01
    own = [1.0] * 26 + [5 / 6] * 26 + [1.0] * 300
    ref = [0.0] * 26 + [1.0] * 26 + [1.0] * 300
    t = sign_flip_test(own, ref, 6)
    assert (t["only"], t["only_reference"], t["sum"]) == (26, 26, 26 * 6 - 26)
    assert t["p"] < 1e-4 and verdict(t) == "beats"
    assert verdict(sign_flip_test(ref, own, 6)) == "loses to"


def test_a_pool_pairs_objects_that_every_member_ran():
    rows = [_row("petri-net", "petri-net", i, True) for i in range(4)]
    rows += [_row("ppo", "seed0", i, True) for i in range(4)]
    rows += [_row("ppo", "seed1", i, True) for i in range(3)]
    with pytest.raises(ValueError, match="object 3 was not run once by each of its 2 members"):
        compare(rows)


def test_the_ceiling_is_any_run_and_the_gap_is_the_plans():
    wins = {"petri-net": [1, 1, 0, 0], "no-coordination": [1, 0, 0, 0],
            "petri-net, true plan": [1, 1, 1, 0], "no-coordination, true plan": [0, 0, 0, 0]}
    s = summarise({k: [bool(x) for x in v] for k, v in wins.items()}, [SCENARIOS[1]] * 4,
                  [7, 8, 9, 10])
    assert s["ceiling"] == 0.75 and s["only_privileged"] == 1
    # the plan 0.25, the ceiling 0.75: the Petri net's 0.5 closes half of the gap
    assert s["runs"]["petri-net"]["gap_closed"] == pytest.approx(0.5)
    assert s["runs"]["no-coordination"]["gap_closed"] == 0.0
    assert [o["seed"] for o in s["nothing_grasps"]] == [10]


def test_on_the_planned_object_the_true_plan_is_the_plan():
    # scenario 1 is the planned object itself: the privileged runs repeat the others
    runs = object_runs(SCENARIOS[1], 0)
    assert set(runs) == {name for name, _, _ in RUNS}
    assert runs["petri-net"] == runs["petri-net, true plan"]
    assert runs["no-coordination"] == runs["no-coordination, true plan"]


def test_the_benchmark_refuses_runs_of_another_env_before_it_runs(tmp_path):
    import json
    import zipfile

    from fluidgrip_env.baselines.benchmark import run_benchmark

    run = tmp_path / "old"
    run.mkdir()
    with zipfile.ZipFile(run / "model.zip", "w") as z:
        z.writestr("data", "{}")
    (run / "train.json").write_text(json.dumps({"algo": "ppo", "seed": 0,
                                                "action_mode": "residual",
                                                "env_id": "FluidGrip-v4"}))
    out = tmp_path / "bench"
    with pytest.raises(ValueError, match=rf"trained on FluidGrip-v4, not {LATEST}; "
                                         r"benchmark it with --env FluidGrip-v4"):
        run_benchmark([str(run)], 2, str(out))
    assert not out.exists()


def _ceiling_script():
    import importlib.util

    return importlib.import_module("scripts.bench_ceiling")


def test_the_ceiling_script_writes_its_results_and_refuses_bad_counts(tmp_path, capsys):
    import json

    script = _ceiling_script()
    assert script.main(["--objects", "0", "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: --objects must be in 1..100000, got 0"
    assert not (tmp_path / "no").exists()
    out = tmp_path / "yes"
    assert script.main(["--objects", "2", "--workers", "1", "--out", str(out)]) == 0
    r = json.loads((out / "ceiling.json").read_text())
    assert r["objects"] == 2 and set(r["wins"]) == {name for name, _, _ in RUNS}
    ceiling = [any(w[i] for w in r["wins"].values()) for i in range(2)]
    assert r["ceiling"] == sum(ceiling) / 2
    assert (out / "ceiling.md").read_text().startswith("Command: `")


def test_the_pareto_front_keeps_what_nothing_beats_in_both():
    import importlib.util

    mod = importlib.import_module("scripts.pareto")
    pts = [{"name": n, "success": s, "q_e": q} for n, s, q in
           (("a", 0.90, 6.0), ("b", 0.95, 8.0), ("c", 0.90, 7.0), ("d", 0.95, 9.0),
            ("e", 0.99, 9.0))]
    assert [p["name"] for p in mod.front(pts)] == ["a", "b", "e"]
