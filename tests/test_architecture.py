"""The installed layout: every package listed, `fluidgrip_env.baselines` unshadowable."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_installed():
    # pyproject lists the packages by hand (the baselines mapping rules out `find`): a new
    # subpackage missing from the list would be left out of a wheel
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapped = conf["package-dir"]
    tree = {".".join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / "fluidgrip_env").rglob("__init__.py")}
    tree |= {"fluidgrip_env.baselines" + "".join("." + s for s in p.parent.relative_to(
        ROOT / "baselines").parts) for p in (ROOT / "baselines").rglob("__init__.py")}
    assert set(conf["packages"]) == tree
    assert mapped == {"fluidgrip_env.baselines": "baselines"}


def test_a_folder_called_baselines_does_not_shadow_ours(tmp_path):
    decoy = tmp_path / "baselines"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise ImportError('the decoy was imported')\n")
    (decoy / "policies.py").write_text("raise ImportError('the decoy was imported')\n")
    code = ("import fluidgrip_env.baselines.policies as p, fluidgrip_env.baselines.cli as c; "
            "print(p.__file__); print(c.__file__)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split():
        assert Path(line).resolve().parent == ROOT / "baselines"


def test_the_command_runs_beside_a_folder_called_baselines(tmp_path):
    exe = shutil.which("fluidgrip")
    if exe is None:
        pytest.skip("the fluidgrip command is not installed")
    decoy = tmp_path / "baselines"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise ImportError('the decoy was imported')\n")
    proc = subprocess.run([exe, "evaluate", "--scenario", "2", "--policy", "petri-net"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Table III" in proc.stdout


def _layers() -> list[list[str]]:
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = text.split("```layers\n", 1)[1].split("```", 1)[0]
    return [line.split(":", 1)[1].split() for line in block.splitlines() if line.strip()]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[0] == "baselines":
        parts.insert(0, "fluidgrip_env")
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The package's modules that `path` imports (anywhere in the file, lazily too)."""
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # `from pkg import mod` imports the submodule where there is one
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                     else node.module for a in node.names]
        else:
            continue
        out |= {n for n in names if n.split(".")[0] == "fluidgrip_env"}
    return out


def _layer_of(name: str, layers) -> int:
    import fnmatch

    hits = [i for i, pats in enumerate(layers) if any(fnmatch.fnmatchcase(name, p) for p in pats)]
    assert hits, f"{name} is in no layer of docs/architecture.md"
    return min(hits)


def test_imports_point_one_way():
    layers = _layers()
    files = list((ROOT / "fluidgrip_env").rglob("*.py")) + list((ROOT / "baselines").rglob("*.py"))
    modules = {_module_name(f) for f in files}
    upward = []
    for f in files:
        me = _module_name(f)
        mine = _layer_of(me, layers)
        for dep in _imports(f, modules):
            if _layer_of(dep, layers) > mine:
                upward.append(f"{me} imports {dep}")
    assert not upward, upward


def test_the_simulation_holds_the_physics_alone():
    # below the agent's references: no plan, no monitor of the phases, no task, no observation
    # (the env's core composes them with it); the layers above would allow the first two
    files = list((ROOT / "fluidgrip_env" / "simulation").glob("*.py"))
    modules = {_module_name(f) for f in (ROOT / "fluidgrip_env").rglob("*.py")}
    above = ("fluidgrip_env.plan", "fluidgrip_env.scenarios", "fluidgrip_env.coordination",
             "fluidgrip_env.task", "fluidgrip_env.envs")
    assert files
    deps = {d for f in files for d in _imports(f, modules)}
    assert not [d for d in deps if d in above or d.startswith(tuple(a + "." for a in above))]


def test_the_import_check_sees_an_upward_import(tmp_path):
    # the checker itself: a plant module importing the env is caught
    bad = tmp_path / "bad.py"
    bad.write_text("from fluidgrip_env.envs.fluidgrip import FluidGripEnv\n")
    deps = _imports(bad, {"fluidgrip_env.envs.fluidgrip"})
    layers = _layers()
    assert _layer_of("fluidgrip_env.plant.bad", layers) < max(_layer_of(d, layers) for d in deps)


def test_nothing_imports_the_top_level_name_baselines():
    # from the repository's root `baselines` would resolve to the source folder as a package of
    # its own: the same files as a second set of modules, where a monkeypatch or an isinstance
    # check silently misses
    import re

    pattern = re.compile(r"^\s*(import|from)\s+baselines\b", re.M)
    files = [p for d in ("fluidgrip_env", "baselines", "tests", "scripts")
             for p in (ROOT / d).rglob("*.py")]
    assert not [str(p.relative_to(ROOT)) for p in files if pattern.search(p.read_text())]


def _positional_parameters(path: Path) -> list[tuple[str, int]]:
    import ast

    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            out.append((node.name, len(a.posonlyargs) + len(a.args) + (1 if a.vararg else 0)))
    return out


def test_no_function_takes_more_than_twelve_positional_parameters():
    """Data that travels together travels as one bundle (plant.bundles, simulation.sample's,
    episode.StepState/StepTables); keyword-only options (an env's constructor) are options."""
    files = [p for d in ("fluidgrip_env", "baselines") for p in (ROOT / d).rglob("*.py")]
    long = [(str(p.relative_to(ROOT)), name, n) for p in files
            for name, n in _positional_parameters(p) if n > 12]
    assert not long


def test_the_parameter_count_sees_a_long_list(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f(" + ", ".join(f"a{i}" for i in range(13)) + "):\n    pass\n")
    assert _positional_parameters(f) == [("f", 13)]
