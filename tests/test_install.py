"""scripts/install.sh says its stages and is a no-op when nothing changed (issue 47, item 7),
run against a stand-in Python that logs what pip is asked."""

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FAKE = """#!/usr/bin/env bash
if [[ "$1" == "-m" && "$2" == "pip" ]]; then echo "pip $*" >> "{log}"; exit 0; fi
if [[ "$1" == "--version" ]]; then echo "Python 3.11.7"; fi
exit 0
"""


def _install(tmp_path, **env) -> subprocess.CompletedProcess:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    py = bin_dir / "python-standin"
    py.write_text(FAKE.format(log=tmp_path / "pip.log"))
    (bin_dir / "fluidgrip").write_text("#!/bin/sh\n")
    for f in (py, bin_dir / "fluidgrip"):
        f.chmod(0o755)
    return subprocess.run(["bash", str(ROOT / "scripts" / "install.sh")], capture_output=True,
                          text=True, timeout=120,
                          env={**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}",
                               "PYTHON": str(py), "INSTALL_STAMP": str(tmp_path / "stamp"),
                               **env})


def test_the_install_says_its_stages_and_skips_when_nothing_changed(tmp_path):
    first = _install(tmp_path)
    assert first.returncode == 0, first.stderr
    stages = [line.split()[1] for line in first.stderr.splitlines() if "/4 " in line]
    assert stages == ["1/4", "2/4", "3/4", "4/4"]
    pip = (tmp_path / "pip.log").read_text().splitlines()
    assert len(pip) == 2 and pip[1].endswith('-e .[rl,ray,dev]')
    again = _install(tmp_path)
    assert again.returncode == 0 and "nothing changed since the last install" in again.stderr
    assert len((tmp_path / "pip.log").read_text().splitlines()) == 2  # pip not asked again
    forced = _install(tmp_path, FORCE="1")
    assert forced.returncode == 0 and "4/4" in forced.stderr
    assert len((tmp_path / "pip.log").read_text().splitlines()) == 4
