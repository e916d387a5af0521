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

PRESHAPE, WAITING_CONTACT, GRASP, WAITING_RELEASE, REMOVAL = 1, 2, 3, 4, 5


@njit(cache=True)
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
    if n_on == n and all_before:
        phase[:] = GRASP
    elif any_before:
        for i in range(n):
            if phase[i] == PRESHAPE and contact[i]:
                phase[i] = WAITING_CONTACT
    elif n_on == 0 and all_held:
        phase[:] = REMOVAL
    else:
        for i in range(n):
            if phase[i] == GRASP and not contact[i]:
                phase[i] = WAITING_RELEASE


@njit(cache=True)
def fire_rows(phase, rows, contact, reached):
    """`fire` for the batch rows `rows` of phase (B, n); contact row j belongs to rows[j];
    reached (B, REMOVAL + 1) gets column p set once a finger of the row is in phase p."""
    for j in range(rows.shape[0]):
        i = rows[j]
        fire(phase[i], contact[j])
        for f in range(phase.shape[1]):
            reached[i, phase[i, f]] = True


class GraspPetriNet:
    """Token positions (phases) of n fingers; `step(contact)` fires the enabled transitions."""

    def __init__(self, n_fingers: int):
        if n_fingers < 1:
            raise ValueError(f"n_fingers must be >= 1, got {n_fingers}")
        self.n = n_fingers
        self.reset()

    def reset(self) -> None:
        self.phase = np.full(self.n, PRESHAPE, dtype=np.int64)
        self.phase_list = [PRESHAPE] * self.n  # the same phases as a list, for cheap reads
        self.reached = {PRESHAPE}
        self.k_sp3: int | None = None
        self.k_sp5: int | None = None

    def step(self, contact, k: int) -> np.ndarray:
        """Fire on the contact flags of sample k; returns the phases (a view, do not modify)."""
        c = np.asarray(contact, dtype=bool)
        if c.shape != (self.n,):
            raise ValueError(f"contact must have {self.n} entries, got {c.size}")
        fire(self.phase, c)
        ph = self.phase.tolist()
        n = self.n
        if self.k_sp3 is None and ph.count(GRASP) == n:
            self.k_sp3 = k
        if self.k_sp5 is None and ph.count(REMOVAL) == n:
            self.k_sp5 = k
        self.reached.update(ph)
        self.phase_list = ph
        return self.phase

    def state(self) -> dict:
        return {"phase": self.phase.copy(), "reached": sorted(self.reached),
                "k_sp3": self.k_sp3, "k_sp5": self.k_sp5}

    def set_state(self, s: dict) -> None:
        self.phase = np.array(s["phase"], dtype=np.int64)
        self.phase_list = self.phase.tolist()
        self.reached = set(s["reached"])
        self.k_sp3 = s["k_sp3"]
        self.k_sp5 = s["k_sp5"]
