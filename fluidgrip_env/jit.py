"""Compile options shared by the package's numba kernels.

`NO_RUNTIME` compiles a function without numba's reference counting (`_nrt=False`, the option
numba itself uses for its allocation-free helpers). A function compiled with the runtime increfs
every array argument on entry and decrefs it on return, each an atomic (locked) instruction:
~20 per right-hand-side call, which made about a quarter of a sample's time. The kernels
allocate nothing and keep no reference past a call, so there is nothing to count; numba refuses
an allocation in such a function when it compiles it.
"""

NO_RUNTIME = {"_nrt": False}
