"""scripts/bench_step_ab.py says which checkout it measured and what the run it replaces gave."""

import importlib.util
import json
from pathlib import Path

import fluidgrip_env

ROOT = Path(__file__).resolve().parents[1]
ab = importlib.import_module("scripts.bench_step_ab")


def test_the_version_is_the_checkout_s():
    assert ab.checkout_version().split(" ")[0] == fluidgrip_env.__version__


def test_the_run_replaced_is_quoted_with_its_version(tmp_path):
    assert ab._previous(str(tmp_path), True) == "No earlier run in this folder."
    old = {"reference": "0.8.0 (531c963)", "version": "0.23.0 (5965678)",
           "scenarios": {"1": {"ratio_median": 0.98, "instruction_ratio": 0.9702},
                         "5": {"ratio_median": 1.01, "instruction_ratio": 0.9719}}}
    (tmp_path / "step_ab.json").write_text(json.dumps(old))
    said = ab._previous(str(tmp_path), True)
    assert "0.23.0 (5965678)" in said and "instructions 0.970 / 0.972" in said
    assert "time 0.980 / 1.010" in ab._previous(str(tmp_path), False)
    del old["scenarios"]["5"]["instruction_ratio"]  # a run made without --instructions
    (tmp_path / "step_ab.json").write_text(json.dumps(old))
    assert ab._previous(str(tmp_path), True) == "The run it replaces has no such ratios."
