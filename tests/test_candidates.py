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


def test_the_committed_candidates_build():
    from fluidgrip_env.versions import with_changes

    for changes in json.loads((ROOT / "benchmarks" / "candidates" / "changes.json")
                              .read_text()).values():
        with_changes(changes)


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


def test_the_ids_score_as_evaluate_counts_them(tmp_path, paper_runs):
    from fluidgrip_env.baselines.evaluate import evaluate
    from fluidgrip_env.metrics import paper_agreement, yardsticks

    f = tmp_path / "c.json"
    f.write_text(json.dumps({"hold": {"plan.hold": ["torque", "posture"]}}))
    out = tmp_path / "out"
    assert _script().main(["--candidates", str(f), "--seeds", "2", "--objects", "2",
                           "--workers", "1", "--out", str(out)]) == 0
    got = json.loads((out / "candidates.json").read_text())["candidates"]
    assert list(got) == ["v4", "v5", "hold"]  # the registered ids first
    v4 = evaluate(["petri-net", "no-coordination"], range(1, 7), env_id="FluidGrip-v4")
    for r, recs in ((got["v4"], v4), (got["v5"], list(paper_runs.values()))):
        assert r["entries"] == paper_agreement(recs)[0]
        assert r["kinds"] == {k: list(v) for k, v in yardsticks(recs).kinds.items()}
    r = got["v4"]
    assert r["claims"] and len(r["noise"]["dq_mean"]) == 6
    assert (out / "candidates.md").read_text().startswith("Command: `")


def test_candidates_are_compared_with_mcnemar_on_the_same_objects():
    bc = _script()
    wins = {"a": {"wins": {"petri-net": [True, True, False, False, True]}},
            "b": {"wins": {"petri-net": [True, False, True, True, True]}}}
    r = bc.paired(wins)["b"]
    # discordant objects: 2 only b grasps, 1 only a grasps; exact two-sided p of 1 in 3
    assert (r["only"], r["only_reference"]) == (2, 1) and r["p"] == pytest.approx(1.0)
