"""The examples in the docs run as written."""

import doctest
import re
from pathlib import Path

import fluidgrip_env.envs.fluidgrip as env_module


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
    assert {1, 2, 3, 5} <= set(eval(shown))  # scenario 5 waits in phase 2, then completes


def test_readme_core_example():
    # the env's core without Gymnasium, as the README prints it
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    code = re.findall(r"```python\n(.*?)```", readme, re.S)[1]
    assert "EnvCore" in code
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["failed"] is False and ns["core"].k == 1
