"""scripts/bench_candidates.py: candidates as GripperParams changes, scored per kind."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("bench_candidates",
                                                  ROOT / "scripts" / "bench_candidates.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_candidates"] = mod  # the pool's workers find its functions by name
    spec.loader.exec_module(mod)
    return mod


def test_a_candidate_is_the_defaults_with_its_changes():
    bc = _script()
    p = bc.params_of({"plan.hold": ["torque", "posture"], "controller.angle_tolerance": 0.05})
    assert p.plan.hold == ("torque", "posture") and p.controller.angle_tolerance == 0.05
    assert p.controller.flow_gain == bc.GripperParams().controller.flow_gain
    # the committed candidates all build
    for changes in json.loads((ROOT / "benchmarks" / "candidates" / "changes.json")
                              .read_text()).values():
        bc.params_of(changes)


@pytest.mark.parametrize("changes,arg", [({"v4": {"controller.nothing": 1.0}}, None),
                                         ({"v4": {}}, "--seeds=1")])
def test_bad_candidates_or_arguments_are_one_line_errors(tmp_path, capsys, changes, arg):
    f = tmp_path / "c.json"
    f.write_text(json.dumps(changes))
    argv = ["--candidates", str(f), "--out", str(tmp_path / "out")] + ([arg] if arg else [])
    assert _script().main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --") and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_the_defaults_score_as_evaluate_counts_them(tmp_path, paper_runs):
    from fluidgrip_env.metrics import paper_agreement

    f = tmp_path / "c.json"
    f.write_text(json.dumps({"v4": {}}))
    out = tmp_path / "out"
    assert _script().main(["--candidates", str(f), "--seeds", "2", "--objects", "2",
                           "--workers", "1", "--out", str(out)]) == 0
    r = json.loads((out / "candidates.json").read_text())["candidates"]["v4"]
    assert r["entries"] == paper_agreement(list(paper_runs.values()))[0]
    assert r["claims"] and len(r["noise"]["dq_mean"]) == 6
    assert (out / "candidates.md").read_text().startswith("Command: `")


def test_candidates_are_compared_with_mcnemar_on_the_same_objects():
    bc = _script()
    wins = {"a": {"wins": {"petri-net": [True, True, False, False, True]}},
            "b": {"wins": {"petri-net": [True, False, True, True, True]}}}
    r = bc.paired(wins)["b"]
    # discordant objects: 2 only b grasps, 1 only a grasps; exact two-sided p of 1 in 3
    assert (r["only"], r["only_reference"]) == (2, 1) and r["p"] == pytest.approx(1.0)
