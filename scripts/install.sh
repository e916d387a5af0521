#!/usr/bin/env bash
# Installs fluidgrip_env with its RL, Ray and dev extras into the current Python, saying each
# stage on stderr; a no-op when nothing it installs from has changed since its last run here
# (FORCE=1 reinstalls).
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
STAMP=${INSTALL_STAMP:-build/install.stamp}  # build/ is ignored by git
say() { echo "install.sh: $*" >&2; }
elapsed() { echo "$(( $(date +%s) - T0 )) s"; }

# what the install depends on: the interpreter, the project files, every package source (the
# kernels compiled ahead of time are built from them)
state=$({ command -v "$PY"; "$PY" --version 2>&1; cat pyproject.toml setup.py scripts/install.sh
          find fluidgrip_env baselines -name '*.py' -print0 | sort -z | xargs -0 cat; } \
        | sha1sum | cut -d' ' -f1)
installed() {  # this tree's package, importable from outside it, its command, the RL extra
    local here=$PWD
    (cd / && "$PY" -c "import os, sys, fluidgrip_env, fluidgrip_env.baselines.cli, stable_baselines3
sys.exit(os.path.commonpath([os.path.realpath(fluidgrip_env.__file__), sys.argv[1]]) != sys.argv[1])" \
        "$(realpath "$here")" >/dev/null 2>&1) && command -v fluidgrip >/dev/null 2>&1
}
if [[ "${FORCE:-0}" != 1 && -f "$STAMP" && "$(cat "$STAMP")" == "$state" ]] && installed; then
    say "nothing changed since the last install ($PY); skipped (FORCE=1 reinstalls)"
    exit 0
fi
T0=$(date +%s)
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    say "1/4 torch 2.13.0 (none installed)"
    "$PY" -m pip install --quiet "torch==2.13.0"
else
    say "1/4 torch: $("$PY" -c 'import torch; print(torch.__version__)') is installed, kept"
fi
BUILD_REQUIRES=("setuptools>=64" "numba>=0.59" "numpy>=1.24" "gymnasium>=1.0" "scipy>=1.10")
say "2/4 build requirements: ${BUILD_REQUIRES[*]} ($(elapsed))"
"$PY" -m pip install --quiet "${BUILD_REQUIRES[@]}"
say "3/4 fluidgrip-env, editable, with the rl, ray and dev extras; compiles the kernels ($(elapsed))"
"$PY" -m pip install --quiet --no-build-isolation -e ".[rl,ray,dev]"
say "4/4 check ($(elapsed))"
(cd / && "$PY" -c "import fluidgrip_env; from fluidgrip_env.compiled import aot
print(f'install.sh: fluidgrip_env {fluidgrip_env.__version__}, kernels compiled ahead of time:',
      'yes' if aot.compiled_module() is not None else 'no (numba JIT at first use)')" >&2)
mkdir -p "$(dirname "$STAMP")"
echo "$state" > "$STAMP"
say "done in $(elapsed)"
