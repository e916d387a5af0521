"""Initial plant state: fingers resting on their open stops, chambers at zero gauge pressure."""

from __future__ import annotations

import numpy as np

from fluidgrip_env.layout import STATE
from fluidgrip_env.params import GripperParams, ObjectParams


def initial_state(p: GripperParams, obj: ObjectParams) -> np.ndarray:
    """Each finger rests on its open stop, where the stop spring balances the elastic return
    (-k_stop phi0 = tau0 + k_E phi0); each chamber holds the fluid volume that gives zero gauge
    pressure there, so the contact detection starts from a true zero torque, and the gripper is
    at rest: without a command it stays where it is, unless the object already touches a finger
    (docs/model.md, start state)."""
    N = p.n_joints
    x = np.zeros(STATE.size(N))
    o = STATE.offsets(N)
    for q, jp in enumerate(p.joints()):
        phi0 = -jp.return_torque / (p.contact.stop_stiffness + jp.return_stiffness)
        x[o["phi"] + q] = phi0
        x[o["volume"] + q] = jp.dead_volume + jp.displacement * (
            phi0 - jp.displacement_taper * phi0 * phi0 / (2.0 * jp.stroke))
    x[o["ox"]], x[o["oy"]] = obj.position
    return x
