"""Every flat array the kernels share with Python, declared once: its blocks in order, each a
name and a size in joints ("N"), fingers ("n") or entries.

A `Layout` yields both sides from the one declaration: for the kernels, each block's offset as
a compile-time triple (a, b, c), offset = a N + b n + c, which `at` evaluates (module-level
tuples are constants to numba, and `at` is inlined, so `at(X_OX, N, 0)` compiles to the
`4 * N + 1` it stands for);
for Python, the offsets, the size and named views of an array.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fluidgrip_env.jit import NO_RUNTIME


class Layout:
    """The blocks (name, size) of one flat array, size "N", "n" or a positive int."""

    def __init__(self, name: str, blocks: tuple):
        self.name = name
        self.blocks = tuple(blocks)
        self._coef = {}
        a = b = c = 0
        for block, size in self.blocks:
            self._coef[block] = (a, b, c)
            if size == "N":
                a += 1
            elif size == "n":
                b += 1
            else:
                c += int(size)
        self._end = (a, b, c)

    def coef(self, block: str) -> tuple[int, int, int]:
        """(a, b, c) of the block's offset a N + b n + c: the kernels' constant."""
        return self._coef[block]

    def offsets(self, N: int, n: int = 0) -> dict[str, int]:
        return {block: a * N + b * n + c for block, (a, b, c) in self._coef.items()}

    def size(self, N: int, n: int = 0) -> int:
        a, b, c = self._end
        return a * N + b * n + c

    def widths(self, N: int, n: int = 0) -> dict[str, int]:
        return {block: N if s == "N" else n if s == "n" else int(s) for block, s in self.blocks}

    def views(self, array: np.ndarray, N: int, n: int = 0) -> dict[str, np.ndarray]:
        """Each block of `array` (of this layout for N joints, n fingers) as a view."""
        if array.shape[-1] != self.size(N, n):
            raise ValueError(f"{self.name} needs {self.size(N, n)} entries for {N} joints and "
                             f"{n} fingers, got {array.shape[-1]}")
        o, w = self.offsets(N, n), self.widths(N, n)
        return {block: array[..., o[block]:o[block] + w[block]] for block in o}


# inlined in numba's IR (as a call, LLVM left it a call in the integrator's loop); integer
# arithmetic only, so the caller's float options (dynamics.KERNEL) do not apply to it
@njit(cache=True, inline="always", **NO_RUNTIME)
def at(coef, N, n):
    """A block's offset from its Layout.coef triple, for N joints and n fingers."""
    return coef[0] * N + coef[1] * n + coef[2]


# the plant's state x: angles, angular velocities, chamber volumes, pad-friction elements (one
# per link), the pump speed, the object's position and velocity, the pumped volume and the push
# impulse (quadratures), the line pressure (Newton's start value; its rate is zero)
STATE = Layout("x", (("phi", "N"), ("omega", "N"), ("volume", "N"), ("xi", "N"), ("nu", 1),
                     ("ox", 1), ("oy", 1), ("ovx", 1), ("ovy", 1), ("pumped", 1), ("push", 1),
                     ("p_line", 1)))
(X_PHI, X_OMEGA, X_VOLUME, X_XI, X_NU, X_OX, X_OY, X_OVX, X_OVY, X_PUMPED, X_PUSH,
 X_PLINE) = (STATE.coef(b) for b, _ in STATE.blocks)
