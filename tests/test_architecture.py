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
