"""docs/results.md and the README's headline are what the committed benchmark JSON gives, and
the paper's comparison in that JSON is what the env gives now."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_page_is_the_one_its_json_gives():
    doc = _script("results_doc")
    assert (ROOT / "docs" / "results.md").read_text() == doc.generate(), (
        "docs/results.md is stale: python scripts/results_doc.py --write")


def test_the_readme_headline_is_the_one_its_json_gives():
    doc = _script("results_doc")
    readme = (ROOT / "README.md").read_text()
    assert doc.headline() in readme
    assert readme.count(doc.HEAD) == 1 and readme.count(doc.TAIL) == 1


def test_a_changed_figure_in_the_json_changes_the_page(monkeypatch):
    doc = _script("results_doc")
    real = doc._load

    def changed(name):
        d = real(name)
        if name == "yardsticks.json":
            d["policies"]["petri-net"]["is_success"] = 0.5
        return d

    monkeypatch.setattr(doc, "_load", changed)
    assert "| petri-net | 0.500 |" in doc.generate()
    assert "grasps 0.500 of them" in doc.headline()


def test_the_papers_comparison_in_the_json_is_current():
    fresh = json.loads(json.dumps(_script("bench_paper").measure()))
    committed = json.loads((ROOT / "benchmarks" / "paper.json").read_text())
    for key in ("env_id", "within", "total", "claims", "records"):
        assert fresh[key] == committed[key], (
            f"benchmarks/paper.json is stale ({key}): python scripts/bench_paper.py --out "
            "benchmarks, then python scripts/results_doc.py --write")


def test_the_readme_is_a_reference_of_at_most_1200_words():
    words = (ROOT / "README.md").read_text().split()
    assert len(words) <= 1200
