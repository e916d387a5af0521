"""Layout of the controller/detection state vector `cs` (float64) for N joints and n fingers.

Blocks of N entries, at block * N: the last valve commands, torque-mode flags, joint contact flags,
off-counters of the detection, torque estimates M_hat, measured angles, measured chamber pressures,
velocity estimates. Then scalars at 8N: last non-zero pump direction, integral of the pump PI,
last pump command, measured line pressure. Then one contact flag per finger at 8N + NSCAL.
"""

from numba import njit

C_VALVE, C_TMODE, C_CJ, C_OFF, C_MHAT, C_PHIM, C_PAM, C_OMM = range(8)
NBLOCK = C_OMM + 1  # the counts: the last index + 1
C_SIG, C_INTEG, C_UP, C_PLM = range(4)
NSCAL = C_PLM + 1


def scalars_at(n_joints: int) -> int:
    """Index of the first scalar (C_SIG) in `cs`."""
    return NBLOCK * n_joints


def finger_contacts_at(n_joints: int) -> int:
    """Index of the first finger contact flag in `cs`."""
    return NBLOCK * n_joints + NSCAL


# the kernels' copies; Python calls the plain functions, since calling a jitted one from Python
# would start numba's compiler (about half a second) where the kernels were compiled ahead of time
c_sc = njit(cache=True)(scalars_at)
c_cf = njit(cache=True)(finger_contacts_at)


def control_state_size(n_joints: int, n_fingers: int) -> int:
    return NBLOCK * n_joints + NSCAL + n_fingers
