"""The examples in the docs run as written."""

import doctest
import re
from pathlib import Path

import fluidgrip_env.envs.fluidgrip as env_module

ROOT = Path(__file__).parents[1]


def test_env_docstring_example():
    result = doctest.testmod(env_module)
    assert result.attempted > 0 and result.failed == 0


def test_readme_example(capsys):
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    code = re.findall(r"```python\n(.*?)```", readme, re.S)[0]
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    shown = re.search(r"# (\[[\d, ]+\]) \.\.\.", code).group(1)  # the output the README shows
    assert out.startswith(shown) and out.strip().endswith("True")
    printed = [int(v) for v in re.match(r"\[([\d, ]+)\]", out).group(1).split(",")]
    assert {1, 2, 3, 5} <= set(printed)  # scenario 5 waits in phase 2, then completes


def test_the_core_example():
    # the env's core without Gymnasium, as docs/architecture.md prints it
    text = (ROOT / "docs" / "architecture.md").read_text()
    code = re.findall(r"```python\n(.*?)```", text, re.S)[0]
    assert "EnvCore" in code
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["failed"] is False and ns["core"].k == 1


def test_the_readme_comparison_runs_as_written(capsys):
    readme = (ROOT / "README.md").read_text()
    code = next(c for c in re.findall(r"```python\n(.*?)```", readme, re.S)
                if "compare_policies" in c)
    exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    shown = eval(capsys.readouterr().out)
    # every policy but the Petri net itself, each with a verdict against it
    assert [g for g, *_ in shown] == ["Firmer", "no-coordination"]
    assert all(v in ("beats", "loses to", "no significant difference from") for _, v, _ in shown)


def test_the_readme_cites_the_paper_and_links_its_figures():
    readme = (ROOT / "README.md").read_text()
    assert "SFB 588" in readme and "grasp phase" in readme
    assert "fluidgrip_env/data/paper_tables.json" in readme
    for link in re.findall(r"\]\((docs/fig[35]_[^)]+\.png)\)", readme):
        assert (ROOT / link).is_file(), link
    assert len(re.findall(r"\]\((docs/fig[35]_[^)]+\.png)\)", readme)) == 2
    data = (ROOT / "fluidgrip_env" / "data" / "paper_tables.json").read_text()
    assert "finger-coordination-paper.txt" in data  # where the tables come from


def test_the_rl_zoo_command_in_the_readme_reads_the_packaged_file_from_any_folder():
    readme = (ROOT / "README.md").read_text()
    cmd = next(line for line in readme.splitlines() if "rl_zoo3.train" in line)
    assert "--log-folder runs/" in readme and "baselines/hyperparams/" not in cmd
    assert "$(python -m fluidgrip_env.baselines.hyperparams ppo)" in readme


def test_the_model_note_describes_the_model_in_at_most_5000_words():
    # issue 49: the model as it is; the measurements and searches live in docs/calibration.md
    text = (ROOT / "docs" / "model.md").read_text()
    assert len(text.split()) <= 5000
    versions = re.findall(r"\bv\d\b|FluidGrip-v\d|\b0\.\d+\.\d+\b", text)
    assert len(versions) <= 12, versions  # few version names: the CHANGELOG has the releases
    for rule in ("shortest-pulse rule", "resolution"):  # issue 46 asks the note to state them
        assert rule in text


def test_the_changelog_is_in_keep_a_changelog_form_and_names_this_release_first():
    import fluidgrip_env

    text = (ROOT / "CHANGELOG.md").read_text()
    releases = re.findall(r"(?m)^## (.*)$", text)
    assert releases[0].startswith(f"[{fluidgrip_env.__version__}] - ")
    for r in releases:
        assert re.fullmatch(r"\[\d+\.\d+\.\d+\] - \d{4}-\d{2}-\d{2}", r), r
    kinds = set(re.findall(r"(?m)^### (.*)$", text))
    assert kinds <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, kinds
