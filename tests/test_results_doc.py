"""docs/results.md and the README's headline are what the committed benchmark JSON gives, and
the paper's comparison in that JSON is what the env gives now."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script(name):
    return importlib.import_module(f"scripts.{name}")


def test_the_results_page_is_the_one_its_json_gives():
    doc = _script("results_doc")
    assert (ROOT / "docs" / "results.md").read_text() == doc.generate(), (
        "docs/results.md is stale: python scripts/results_doc.py --write")


def test_the_readme_headline_is_the_one_its_json_gives():
    doc = _script("results_doc")
    readme = (ROOT / "README.md").read_text()
    assert doc.headline() in readme
    assert readme.count(doc.HEAD) == 1 and readme.count(doc.TAIL) == 1
    assert doc.install_line() in readme  # the install's figures, from benchmarks/install.json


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
    assert "net grasps 0.500," in doc.headline()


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


def test_the_development_page_is_the_one_its_json_gives():
    doc = _script("results_doc")
    assert (ROOT / "docs" / "development.md").read_text() == doc.generate_development(), (
        "docs/development.md is stale: python scripts/results_doc.py --write")


def test_every_current_section_is_measured_on_the_latest_id_and_names_its_objects():
    import re

    from fluidgrip_env import LATEST

    page = (ROOT / "docs" / "results.md").read_text()
    for section in page.split("\n## ")[1:]:
        title = section.splitlines()[0]
        ids = set(re.findall(r"made by `[^`]+` on (FluidGrip-v\d+)", section))
        labelled = re.search(r"^Learned agents on (FluidGrip-v\d+)", title)
        if labelled:  # learned agents, each id's under its id
            assert ids <= {labelled.group(1)}, title
            continue
        # the step A/B runs the fixed reference release's episodes, which has v4 only
        assert ids - {"FluidGrip-v4"} <= {LATEST} and ids, (title, ids)
        v4 = re.findall(r"made by `([^`]+)` on FluidGrip-v4", section)
        assert all("bench_step_ab" in c for c in v4), (title, v4)
    # development material lives on its own page
    titles = [section.splitlines()[0] for section in page.split("\n## ")[1:]]
    assert not [t for t in titles if "candidate" in t] and "callgrind's inclusive" not in page
    # every Petri-net success on random objects says which objects
    for m in re.finditer(r"Petri net grasps (0\.\d{3})", page):
        near = page[max(0, m.start() - 300):m.end() + 100]
        assert re.search(r"(seeds|objects) \d+-\d+", near), near
