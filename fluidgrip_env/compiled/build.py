"""Compiles the env's entry points (`aot.EXPORTS`) ahead of time into `fluidgrip_env._kernels`.

    python -m fluidgrip_env.compiled.build [OUTPUT]    # default: fluidgrip_env/_kernels*.so

The package build runs it (`setup.py`); run it again after editing a kernel source in an editable
install (until then `aot.pick` sees the stale key and takes numba's JIT, with a warning).

The argument types come from a real env: a child process with `NUMBA_DISABLE_JIT=1` makes one,
resets it and reports `numba.typeof` of the arguments `EnvCore.kernel_calls` (and
`GraspPetriNet._kernel_calls`, for `advance`) gives each entry point, with their `aot.key`.
The compile itself runs in a second child with a throw-away `NUMBA_CACHE_DIR`: numba links the
callees' JIT libraries into the module, and a library loaded from the cache holds machine code
only, not the IR that linking needs.
"""

from __future__ import annotations

import base64
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the source tree that holds fluidgrip_env/


def _child_env(**extra) -> dict:
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(ROOT), env.get("PYTHONPATH"))))
    env.pop("FLUIDGRIP_JIT", None)
    return env


def report_types() -> None:
    """(In the NUMBA_DISABLE_JIT child.) Print name -> (argument types, key), pickled."""
    import numba

    from fluidgrip_env.compiled import aot
    from fluidgrip_env.coordination.petri import GraspPetriNet
    from fluidgrip_env.envs.fluidgrip import FluidGripEnv

    env = FluidGripEnv()
    env.reset(seed=0)
    calls = env.core.kernel_calls() | GraspPetriNet(env.n)._kernel_calls()
    out = {name: (tuple(numba.typeof(x) for x in args), aot.key(name, args))
           for name, args in calls.items()}
    out["sources"] = ((), aot.key("sources", ()))
    sys.stdout.write(base64.b64encode(pickle.dumps(out)).decode())


def _constant(value: int):
    def constant():
        return value
    return constant


def build(output: Path) -> None:
    """Compile the exports into the extension module file `output` (its name decides the module
    name, e.g. `_kernels.cpython-311-x86_64-linux-gnu.so`)."""
    output = Path(output).resolve()
    child = subprocess.run([sys.executable, "-m", "fluidgrip_env.compiled.build", "--report-types"],
                           env=_child_env(NUMBA_DISABLE_JIT="1"), cwd=ROOT,
                           capture_output=True, text=True)
    if child.returncode != 0:
        raise RuntimeError(f"reporting the argument types failed: {child.stderr[-2000:]}")
    with tempfile.TemporaryDirectory() as cache:
        done = subprocess.run([sys.executable, "-m", "fluidgrip_env.compiled.build", "--compile",
                               str(output), child.stdout.strip()],
                              env=_child_env(NUMBA_CACHE_DIR=cache), cwd=ROOT,
                              capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling failed: {done.stderr[-2000:]}")
    print(done.stdout.strip().splitlines()[-1])


def compile_module(output: Path, reported: str) -> None:
    """(In the compiling child.) pycc over the exports with the reported types."""
    import importlib

    import numba
    from numba.core import types

    try:
        from numba.pycc import CC
    except ImportError as e:
        raise RuntimeError(f"numba {numba.__version__} has no numba.pycc ({e}), so the kernels "
                           "cannot be compiled ahead of time; the env runs on numba's JIT "
                           "(its first step in a process compiles for ~25 s, then it is "
                           "cached)") from None

    from fluidgrip_env.compiled.aot import EXPORTS

    found = pickle.loads(base64.b64decode(reported))
    cc = CC(output.name.split(".")[0])
    cc.output_dir, cc.output_file = str(output.parent), output.name
    cc.use_nrt = False  # as jit.NO_RUNTIME: the kernels allocate nothing
    cc.target_cpu = "host"  # as the JIT: the same instructions (FMA), the same results
    for name, module, ret in EXPORTS:
        jitted = getattr(importlib.import_module(module), name)
        argtypes, k = found[name]
        restype = eval(ret, {"__builtins__": {}}, vars(types))  # as numba reads signatures
        cc.export(name, restype(*argtypes))(jitted.py_func)
        cc.export(f"{name}_key", "int64()")(_constant(k))
    cc.export("sources_key", "int64()")(_constant(found["sources"][1]))
    t0 = time.perf_counter()
    cc.compile()
    print(f"fluidgrip_env: compiled {len(EXPORTS)} entry points ahead of time into {output} "
          f"in {time.perf_counter() - t0:.1f} s")


def default_output() -> Path:
    import sysconfig

    return Path(__file__).resolve().parents[1] / f"_kernels{sysconfig.get_config_var('EXT_SUFFIX')}"


if __name__ == "__main__":
    if sys.argv[1:2] == ["--report-types"]:
        report_types()
    elif sys.argv[1:2] == ["--compile"]:
        compile_module(Path(sys.argv[2]), sys.argv[3])
    else:
        build(Path(sys.argv[1]) if len(sys.argv) > 1 else default_output())
