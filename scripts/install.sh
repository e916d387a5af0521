#!/usr/bin/env bash
# Installs fluidgrip_env with its RL, Ray and dev extras into the current Python.
# torch: the CPU wheel 2.13.0 first where no torch is installed (a bare `torch` requirement would
# pull a multi-GB CUDA build); the project itself only asks for torch>=2.3.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    "$PY" -m pip install --quiet "torch==2.13.0"
fi
"$PY" -m pip install --quiet -e ".[rl,ray,dev]"
