"""Model-based contact detection (no contact sensors).

The joint torque the finger exerts on its surroundings is estimated from the measured chamber
pressure and angle with the actuator model: M_hat = p_A a(phi) - tau_E(phi) - D omega_hat
(inertia is negligible at these link masses; omega_hat is the backward difference of the
measured angle).
A joint is in contact once M_hat exceeds M_on and out of contact after `off_samples` consecutive
samples below M_off (hysteresis); a finger is in contact when any of its joints is. With
`DetectionParams.blank_open_valve`, a sample in which the joint's valve was open while its
torque reference pressed (M_s > 0, read as the controller reads it) does not count towards the
off samples: with the valve open the chamber pressure follows the pump line, which the
detection knows from u, not the contact.
With `ideal`, the finger flags are the simulation's true contacts instead, for comparison.
"""

from __future__ import annotations

from numba import njit

from fluidgrip_env.control.controller import torque_reference
from fluidgrip_env.control.layout import (
    CS_CJ,
    CS_CONTACT,
    CS_MHAT,
    CS_OFF,
    CS_OMM,
    CS_PAM,
    CS_PHIM,
    CS_VALVE,
)
from fluidgrip_env.jit import NO_RUNTIME
from fluidgrip_env.layout import at
from fluidgrip_env.plant.dynamics import displacement, return_torque
from fluidgrip_env.plant.layout import J_D, J_M_OFF, J_M_ON, S_BLANK_OPEN, S_OFFN, S_TA


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def torque_estimate(J, q, phim, pam, omm):
    return pam * displacement(J, q, phim) - return_torque(J, q, phim) - J[q, J_D] * omm


@njit(cache=True, error_model="numpy", **NO_RUNTIME)
def detect(cs, J, S, finger_of, phi_meas, pa_meas, m_s, ideal, true_touch):
    """Update measured outputs, estimates and contact flags in cs from one new measurement
    (cs holds the sample's valve commands; m_s are its torque references)."""
    N = phi_meas.shape[0]
    blank = S[S_BLANK_OPEN] > 0.0
    ncf = at(CS_CONTACT, N, 0)
    nf = true_touch.shape[0]
    for f in range(nf):
        cs[ncf + f] = 0.0
    for q in range(N):
        om = (phi_meas[q] - cs[at(CS_PHIM, N, 0) + q]) / S[S_TA]
        cs[at(CS_PHIM, N, 0) + q] = phi_meas[q]
        cs[at(CS_OMM, N, 0) + q] = om
        cs[at(CS_PAM, N, 0) + q] = pa_meas[q]
        mh = torque_estimate(J, q, phi_meas[q], pa_meas[q], om)
        cs[at(CS_MHAT, N, 0) + q] = mh
        if cs[at(CS_CJ, N, 0) + q] < 0.5:
            if mh > J[q, J_M_ON]:
                cs[at(CS_CJ, N, 0) + q] = 1.0
                cs[at(CS_OFF, N, 0) + q] = 0.0
        elif mh < J[q, J_M_OFF]:
            if not (blank and cs[at(CS_VALVE, N, 0) + q] > 0.0
                    and torque_reference(J, S, q, m_s[q]) > 0.0):
                cs[at(CS_OFF, N, 0) + q] += 1.0
            if cs[at(CS_OFF, N, 0) + q] >= S[S_OFFN]:
                cs[at(CS_CJ, N, 0) + q] = 0.0
                cs[at(CS_OFF, N, 0) + q] = 0.0
        else:
            cs[at(CS_OFF, N, 0) + q] = 0.0
        if cs[at(CS_CJ, N, 0) + q] > 0.5:
            cs[ncf + finger_of[q]] = 1.0
    if ideal:
        for f in range(nf):
            cs[ncf + f] = 1.0 if true_touch[f] > 0.5 else 0.0
