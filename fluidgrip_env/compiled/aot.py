"""The env's entry points compiled ahead of time, and the choice between them and numba's JIT.

`python -m fluidgrip_env.compiled.build` (run by the package build, `setup.py`) compiles the jitted
functions that FluidGripEnv and GraspPetriNet call from Python, `EXPORTS`, with `numba.pycc`
into the extension module `fluidgrip_env._kernels`: the same Python source, the same numba and
LLVM, the same options (no reference counting, FMA contraction, the host's CPU). The module needs
no numba at run time, so a process that uses only these entry points never starts numba's
compiler: that start is about 0.5 s (its typing and lowering registries, and scipy.linalg, which
numba imports to look for BLAS), the first step on a cold cache 15-25 s. numba.pycc has been
"pending deprecation" since numba 0.57 while its replacement is developed; a numba without it
fails the build, which then warns, and the JIT remains.

An ahead-of-time function does not check its arguments: an array of another dtype or layout is
read as if it were of the compiled one. So `pick` takes it only where the arguments' dtypes,
dimensions, contiguity and writeability are the ones it was compiled for, and the kernel sources
are the ones it was compiled from, on this CPU (one key over all three, returned by the module's
`<name>_key()`); anywhere else it returns the jitted function. `FLUIDGRIP_JIT=1` in the
environment, or `ENABLED = False`, always takes the JIT.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import warnings

import numpy as np

from fluidgrip_env.compiled.cache import sources_digest

MODULE = "fluidgrip_env._kernels"
# (exported name, module of the jitted function, its return type as numba spells it): what
# FluidGripEnv calls from Python, and GraspPetriNet.step, which the scripted Petri-net policy
# calls every sample
EXPORTS = (("step_sample", "fluidgrip_env.envs.episode", "int64"),
           ("observe", "fluidgrip_env.envs.episode", "none"),
           ("clip_action", "fluidgrip_env.envs.encoding", "boolean"),
           ("judge", "fluidgrip_env.task", "none"),
           ("advance", "fluidgrip_env.coordination.petri", "UniTuple(boolean, 2)"))
ENABLED = os.environ.get("FLUIDGRIP_JIT", "") in ("", "0")

_loaded: dict = {}


def arg_spec(args) -> str:
    """What an ahead-of-time function's machine code assumes of its arguments."""
    parts = []
    for x in args:
        if isinstance(x, np.ndarray):
            f = x.flags
            parts.append(f"{x.dtype.str}:{x.ndim}:{int(f.c_contiguous)}{int(f.writeable)}"
                         f"{int(f.aligned)}")
        elif isinstance(x, tuple):  # a bundle (episode.StepState, StepTables): its fields
            parts.append(f"{type(x).__name__}({arg_spec(x)})")
        else:
            parts.append(type(x).__name__)
    return ",".join(parts)


def host_cpu() -> str:
    """The CPU as LLVM names it, with its features: the module is compiled for the host's
    instructions (AVX-512, FMA, ...), so one built on another machine could crash here."""
    import llvmlite.binding as ll  # imported by numba already, which every kernel module imports

    return f"{ll.get_host_cpu_name()}:{ll.get_host_cpu_features().flatten()}"


def key(name: str, args) -> int:
    """The key of entry point `name` for these arguments and the present kernel sources."""
    if "digest" not in _loaded:  # the sources do not change under a process that loaded them
        _loaded["digest"] = f"{sources_digest()}|{host_cpu()}"
    h = hashlib.sha1(f"{_loaded['digest']}|{name}|{arg_spec(args)}".encode())
    return int(h.hexdigest()[:15], 16)  # fits an int64, the exported function's return type


def compiled_module():
    """The extension module if it is built and was built from the present kernel sources for
    this CPU, else None (warning once where it is stale)."""
    if "module" not in _loaded:
        mod = None
        try:
            mod = importlib.import_module(MODULE)
        except ImportError:
            pass
        if mod is not None and mod.sources_key() != key("sources", ()):
            warnings.warn("fluidgrip_env: the ahead-of-time kernels were built from other kernel "
                          "sources or for another CPU; numba's JIT is used instead (rebuild "
                          "them with `python -m fluidgrip_env.compiled.build` or by reinstalling)",
                          stacklevel=2)
            mod = None
        _loaded["module"] = mod
    return _loaded["module"]


def pick(name: str, jitted, args):
    """The ahead-of-time `name` where it was compiled for `args`, else `jitted`."""
    mod = compiled_module() if ENABLED else None
    if mod is not None and getattr(mod, f"{name}_key")() == key(name, args):
        return getattr(mod, name)
    return jitted
