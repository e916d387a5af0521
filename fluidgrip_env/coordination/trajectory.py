"""Table I: modified references w_s = (phi_s, M_s) from the plan w_r and the grasp phases.

Key times per joint: k_PC (planned contact, eq. 1) and k_PDE (predicted disengagement, eq. 2) come
with the plan; k_RC (real contact, eq. 5) is the sample at which the joint's finger leaves phase 1;
k_SP3 (eq. 8) and k_SP5 (eq. 11) are the first samples with every participating finger in phase 3
resp. 5; k_EQ (eq. 10) is the first sample at or after k_PDE whose planned angle has come back down
to phi_r[k_RC]. The shifts of phases 3 and 5 use the sample at which each joint entered the phase:
under the Petri net all fingers enter 3 (and 5) together, so this is k_SP3 (k_SP5) exactly, and it
stays defined when a learned agent picks phases freely (one finger in 3 alone).

| phase | phi_s[k]                                   | M_s[k]                                  |
|-------|--------------------------------------------|-----------------------------------------|
| 1     | phi_r[k]                                   | 0                                       |
| 2     | phi_r[k_RC]                                | M_hold > 0                              |
| 3     | phi_r[k_RC]                                | M_r[k_PC + k - k_SP3] (M_r[k_max] after)|
| 4     | phi_r[k_RC]                                | M_release < 0                           |
| 5     | phi_r[k_EQ + k - k_SP5] (phi_r[k_max] after) | M_release < 0                         |
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.coordination.petri import (
    GRASP,
    PRESHAPE,
    REMOVAL,
    WAITING_CONTACT,
    WAITING_RELEASE,
)


class TrajectoryModifier:
    """Applies Table I for the joints of the participating fingers.

    Arguments: the plan's phi_r, M_r (k_max x N), k_PC and k_PDE (N,), the hold and release torques
    (N,), and `finger_of` (N,) mapping each joint to its finger index in the phase vector.
    """

    def __init__(self, phi_r, m_r, k_pc, k_pde, m_hold, m_release, finger_of):
        self.phi_r = np.asarray(phi_r, dtype=float)
        self.m_r = np.asarray(m_r, dtype=float)
        self.k_pc = np.asarray(k_pc, dtype=np.int64)
        self.k_pde = np.asarray(k_pde, dtype=np.int64)
        self.m_hold = np.asarray(m_hold, dtype=float)
        self.m_release = np.asarray(m_release, dtype=float)
        self.finger_of = np.asarray(finger_of, dtype=np.int64)
        if np.any(self.m_hold <= 0.0):
            raise ValueError("m_hold must be > 0 N m for every joint (Table I, phase 2)")
        if np.any(self.m_release >= 0.0):
            raise ValueError("m_release must be < 0 N m for every joint (Table I, phases 4-5)")
        self.k_max, self.n = self.phi_r.shape
        self.reset()

    def reset(self) -> None:
        self.k_rc = np.full(self.n, -1, dtype=np.int64)
        self.k_eq = np.full(self.n, -1, dtype=np.int64)
        self.k_in3 = np.full(self.n, -1, dtype=np.int64)
        self.k_in5 = np.full(self.n, -1, dtype=np.int64)
        self.k_sp3: int | None = None
        self.k_sp5: int | None = None

    def key_times(self) -> dict:
        return {"k_pc": self.k_pc.tolist(), "k_pde": self.k_pde.tolist(),
                "k_rc": self.k_rc.tolist(), "k_eq": self.k_eq.tolist(),
                "k_sp3": self.k_sp3, "k_sp5": self.k_sp5}

    def _equal_angle_sample(self, q: int) -> int:
        """eq. 10: first k >= k_PDE with phi_r[k] <= phi_r[k_RC] on the opening ramp."""
        target = self.phi_r[self.k_rc[q], q]
        ks = np.nonzero(self.phi_r[self.k_pde[q]:, q] <= target)[0]
        return int(self.k_pde[q] + ks[0]) if ks.size else self.k_max - 1

    def reference(self, k: int, phases) -> tuple[np.ndarray, np.ndarray]:
        """w_s[k] for every joint, given the fingers' phases at sample k."""
        ph = np.asarray(phases)[self.finger_of]
        kk = min(int(k), self.k_max - 1)
        if self.k_sp3 is None and np.all(np.asarray(phases) == GRASP):
            self.k_sp3 = int(k)
        if self.k_sp5 is None and np.all(np.asarray(phases) == REMOVAL):
            self.k_sp5 = int(k)
        phi_s = np.empty(self.n)
        m_s = np.empty(self.n)
        last = self.k_max - 1
        for q in range(self.n):
            p = ph[q]
            if p != PRESHAPE and self.k_rc[q] < 0:
                self.k_rc[q] = kk
            if p == PRESHAPE:
                phi_s[q] = self.phi_r[kk, q]
                m_s[q] = 0.0
            elif p == WAITING_CONTACT:
                phi_s[q] = self.phi_r[self.k_rc[q], q]
                m_s[q] = self.m_hold[q]
            elif p == GRASP:
                if self.k_in3[q] < 0:
                    self.k_in3[q] = int(k)
                phi_s[q] = self.phi_r[self.k_rc[q], q]
                idx = self.k_pc[q] + int(k) - self.k_in3[q]
                m_s[q] = self.m_r[min(idx, last), q]
            elif p == WAITING_RELEASE:
                phi_s[q] = self.phi_r[self.k_rc[q], q]
                m_s[q] = self.m_release[q]
            elif p == REMOVAL:
                if self.k_eq[q] < 0:
                    self.k_eq[q] = self._equal_angle_sample(q)
                if self.k_in5[q] < 0:
                    self.k_in5[q] = int(k)
                idx = self.k_eq[q] + int(k) - self.k_in5[q]
                phi_s[q] = self.phi_r[min(idx, last), q]
                m_s[q] = self.m_release[q]
            else:
                raise ValueError(f"phase must be in 1..5, got {p}")
        return phi_s, m_s

    def state(self) -> dict:
        return {"k_rc": self.k_rc.copy(), "k_eq": self.k_eq.copy(), "k_in3": self.k_in3.copy(),
                "k_in5": self.k_in5.copy(), "k_sp3": self.k_sp3, "k_sp5": self.k_sp5}

    def set_state(self, s: dict) -> None:
        self.k_rc = np.array(s["k_rc"], dtype=np.int64)
        self.k_eq = np.array(s["k_eq"], dtype=np.int64)
        self.k_in3 = np.array(s["k_in3"], dtype=np.int64)
        self.k_in5 = np.array(s["k_in5"], dtype=np.int64)
        self.k_sp3 = s["k_sp3"]
        self.k_sp5 = s["k_sp5"]
