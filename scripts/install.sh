#!/usr/bin/env bash
# Installs fluidgrip_env with its RL, Ray and dev extras into the current Python.
# torch: 2.13.0 first where no torch is installed, so that the range the project asks for
# (torch>=2.3) installs nothing more. On the machine this project is built on, pip takes a CPU
# wheel of 2.13.0 that lies on its disk; elsewhere pip takes what its index serves (from PyPI on
# Linux x86_64 a CUDA build of several GB): for the CPU build there, install torch first with
# `pip install torch --index-url https://download.pytorch.org/whl/cpu`.
# The build compiles the env's kernels ahead of time with numba (setup.py, ~30 s). It runs
# without build isolation, so that it uses this Python's numba, the one the JIT fallback uses
# (the same machine code either way), and no throw-away build environment is downloaded; so the
# build requirements (pyproject.toml's [build-system] requires, the same list) go in first.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    "$PY" -m pip install --quiet "torch==2.13.0"
fi
BUILD_REQUIRES=("setuptools>=64" "numba>=0.59" "numpy>=1.24" "gymnasium>=1.0" "scipy>=1.10")
"$PY" -m pip install --quiet "${BUILD_REQUIRES[@]}"
"$PY" -m pip install --quiet --no-build-isolation -e ".[rl,ray,dev]"
