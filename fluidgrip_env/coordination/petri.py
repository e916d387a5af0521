"""The Petri net of Fig. 2: grasp phases of the participating fingers from contact flags only.

Places per finger: 1 Preshape, 2 Waiting (own contact, not all fingers), 3 Grasp, 4 Waiting (own
contact lost, not all fingers), 5 Removal. Transitions, fired once per sample on C[k]:
- 1 -> 2 when the finger's own contact appears and not every participating finger touches;
- {1, 2} -> 3 for all fingers at once when every participating finger touches (1 -> 3 directly
  when all touch in the same sample);
- 3 -> 4 when the finger's own contact is lost and not every finger has lost it;
- {3, 4} -> 5 for all fingers at once when every participating finger has lost contact.
The net is 1-bounded (one token per finger) and has no arc back: a finger waiting in 2 keeps
waiting if its contact flickers, and phase 3 is reported "not reached" to the superior level when
the episode ends before it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fluidgrip_env.jit import NO_RUNTIME

PRESHAPE, WAITING_CONTACT, GRASP, WAITING_RELEASE, REMOVAL = 1, 2, 3, 4, 5


@njit(cache=True, **NO_RUNTIME)
def fire(phase, contact):
    """Fire the enabled transitions once: `phase` (int64, one token per finger) is updated in
    place from the contact flags `contact` (bool, one per finger). The net's only copy of its
    rules: GraspPetriNet and the vector env both call it."""
    n = phase.shape[0]
    n_on = 0
    all_before = True
    any_before = False
    all_held = True
    for i in range(n):
        if contact[i]:
            n_on += 1
        before = phase[i] <= WAITING_CONTACT
        all_before = all_before and before
        any_before = any_before or before
        all_held = all_held and (phase[i] == GRASP or phase[i] == WAITING_RELEASE)
    # element loops, not `phase[:] = GRASP`: numba compiles a broadcasting setitem for that, at
    # seconds of cold start
    if n_on == n and all_before:
        for i in range(n):
            phase[i] = GRASP
    elif any_before:
        for i in range(n):
            if phase[i] == PRESHAPE and contact[i]:
                phase[i] = WAITING_CONTACT
    elif n_on == 0 and all_held:
        for i in range(n):
            phase[i] = REMOVAL
    else:
        for i in range(n):
            if phase[i] == GRASP and not contact[i]:
                phase[i] = WAITING_RELEASE


@njit(cache=True, **NO_RUNTIME)
def advance(phase, contact, reached, k_sp, k):
    """`fire` on the contact flags of sample k, then the record kept beside the tokens:
    reached[p] (bool, REMOVAL + 1 entries) set once a finger is in phase p, and k_sp[0] / k_sp[1]
    (int64; -1 = not yet) the first sample with every finger in Grasp / in Removal. Returns
    (every finger in Grasp now, every finger in Removal now)."""
    fire(phase, contact)
    all3 = True
    all5 = True
    for i in range(phase.shape[0]):
        reached[phase[i]] = True
        all3 = all3 and phase[i] == GRASP
        all5 = all5 and phase[i] == REMOVAL
    if k_sp[0] < 0 and all3:
        k_sp[0] = k
    if k_sp[1] < 0 and all5:
        k_sp[1] = k
    return all3, all5


def start_net(phase, reached, k_sp) -> None:
    """The net's arrays (one net's, or a row of a batch's) at the start of a grasp, in place:
    every finger in Preshape, only Preshape reached."""
    phase[:] = PRESHAPE
    reached[:] = False
    reached[PRESHAPE] = True
    k_sp[:] = -1


class GraspPetriNet:
    """Token positions (phases) of n fingers; `step(contact, k)` fires the enabled transitions.

    State in arrays, which the envs' compiled step updates in place through `advance`:
    `phase` (int64, per finger), `reached_mask` (bool, index = phase), `k_sp` (int64: the
    first samples with every finger in Grasp and in Removal, -1 = not yet).

    `choose(name, jitted, args)` picks the function `step` fires through, given the jitted
    `advance` and its arguments (`fluidgrip_env.compiled.aot.pick`, which the env and the
    scripted policies pass, takes the ahead-of-time copy where one was built for them); None:
    the jitted `advance`."""

    def __init__(self, n_fingers: int, choose=None):
        if n_fingers < 1:
            raise ValueError(f"n_fingers must be >= 1, got {n_fingers}")
        self.n = n_fingers
        self.phase = np.full(self.n, PRESHAPE, dtype=np.int64)
        self.reached_mask = np.zeros(REMOVAL + 1, dtype=bool)
        self.k_sp = np.zeros(2, dtype=np.int64)
        self.contact = np.zeros(self.n, dtype=bool)  # the flags fired on, written by the caller
        self._choose = choose
        self.reset()
        self._pick()

    def _pick(self) -> None:
        # the arrays are only ever written in place, so the pick holds for the net's life
        self._advance = advance if self._choose is None else self._choose(
            "advance", advance, self._kernel_calls()["advance"])

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k != "_advance"}  # not picklable

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._pick()

    def _kernel_calls(self) -> dict:
        """name -> arguments of the jitted function `step` calls (compiled.aot.EXPORTS)."""
        return {"advance": (self.phase, self.contact, self.reached_mask, self.k_sp, 0)}

    def reset(self) -> None:
        # in place: the envs hold these arrays in their compiled step's argument list
        start_net(self.phase, self.reached_mask, self.k_sp)

    @property
    def reached(self) -> set[int]:
        return {int(p) for p in np.flatnonzero(self.reached_mask)}

    @property
    def k_sp3(self) -> int | None:
        return None if self.k_sp[0] < 0 else int(self.k_sp[0])

    @property
    def k_sp5(self) -> int | None:
        return None if self.k_sp[1] < 0 else int(self.k_sp[1])

    def step(self, contact, k: int) -> np.ndarray:
        """Fire on the contact flags of sample k; returns the phases (a view, do not
        modify)."""
        c = np.asarray(contact, dtype=bool)
        if c.shape != (self.n,):
            raise ValueError(f"contact must have {self.n} entries, got {c.size}")
        self.contact[:] = c
        self._advance(self.phase, self.contact, self.reached_mask, self.k_sp, int(k))
        return self.phase

    def state(self) -> dict:
        return {"phase": self.phase.copy(), "reached": sorted(self.reached),
                "k_sp3": self.k_sp3, "k_sp5": self.k_sp5}

    def check_state(self, s, k_max: int) -> None:
        """ValueError naming the first bad entry of a `state()` snapshot."""
        if not isinstance(s, dict) or set(s) != {"phase", "reached", "k_sp3", "k_sp5"}:
            raise ValueError("state['monitor'] must be the dict of keys phase, reached, k_sp3, "
                             "k_sp5 that state() returns")
        ph = s["phase"]
        if (not isinstance(ph, np.ndarray) or ph.shape != self.phase.shape
                or ph.dtype != self.phase.dtype or not np.isin(ph, np.arange(1, 6)).all()):
            raise ValueError(f"state['monitor']['phase'] must be an {self.phase.dtype} array of "
                             f"{self.phase.shape[0]} phases in 1..5")
        reached = s["reached"]
        if (not isinstance(reached, (list, tuple, set))
                or not all(isinstance(p, (int, np.integer)) and not isinstance(p, bool)
                           and 1 <= p <= 5 for p in reached)):
            raise ValueError("state['monitor']['reached'] must be a list of phases in 1..5")
        for key in ("k_sp3", "k_sp5"):
            v = s[key]
            if v is not None and not (isinstance(v, (int, np.integer))
                                      and not isinstance(v, bool) and 0 <= v <= k_max):
                raise ValueError(f"state['monitor'][{key!r}] must be None or a sample in "
                                 f"0..{k_max}, got {v!r}")

    def set_state(self, s: dict) -> None:
        self.phase[:] = s["phase"]
        self.reached_mask[:] = False
        self.reached_mask[list(s["reached"])] = True
        self.k_sp[:] = [-1 if s[key] is None else s[key] for key in ("k_sp3", "k_sp5")]
