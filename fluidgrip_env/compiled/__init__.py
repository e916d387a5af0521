"""How the kernels are compiled and chosen, fenced off from the physics and the task.

- `aot`: the entry points compiled ahead of time into `fluidgrip_env._kernels`, and `pick`,
  which takes them only for the argument types they were built for (else numba's JIT).
- `build`: `python -m fluidgrip_env.compiled.build` compiles them (run by `setup.py`).
- `cache`: drops numba's on-disk caches when any kernel source changes.

The kernels themselves (plant, control, coordination, episode) import none of these; they take
their numba options from `fluidgrip_env.jit`. The env and the scripted policies hand `aot.pick`
to the objects that call kernels from Python. Without a working `numba.pycc` the build warns
and everything runs on the JIT.
"""
