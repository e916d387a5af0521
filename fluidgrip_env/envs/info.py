"""The info dicts of FluidGripEnv and FluidGripVectorEnv, each entry declared once here.

`step_fields` names the entries of a step's info as views of the arrays the compiled step
writes, for one env or for rows of a batch alike; `one_step_info` copies one env's out as the
env returns them (arrays, Python floats). The vector env batches the same views, and a row of
its infos is the single env's info bit for bit (tests/test_vector.py). The episode's criteria
are `task.GraspTask.criteria` / `batch_criteria` (metrics.py).
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.envs.episode import E_OBJ_X, E_OBJ_Y, E_TERMS, E_UP, NE_SCALARS, TERMS


def step_fields(ep, flags, phase, N: int) -> dict:
    """The step info's entries as views: `ep`, `flags` and `phase` of one env (the scalars
    are then 0-d views) or of rows (a leading row axis); N joints."""
    return {
        "object_position": ep[..., E_OBJ_X:E_OBJ_Y + 1],  # m, true
        "true_contact": flags[..., 1, :],
        "contact": flags[..., 0, :],  # detected
        "phase": phase,  # the monitor's, per participating finger
        "u_p": ep[..., E_UP],
        "u_v": ep[..., NE_SCALARS:NE_SCALARS + N],
        "reward_terms": {t: ep[..., E_TERMS + j] for j, t in enumerate(TERMS)},  # weighted
    }


def one_step_info(fields: dict) -> dict:
    """One env's info from its `step_fields` (bound once): arrays copied, scalars as floats."""
    info = {}
    for key, v in fields.items():
        if type(v) is dict:
            info[key] = {t: x.item() for t, x in v.items()}
        elif v.ndim:
            info[key] = v.copy()
        else:
            info[key] = v.item()
    return info


def reset_info(plan, part_joints, obj) -> dict:
    """The info of a reset: the plan (w_r for every sample, k_PC, k_PDE, k_max, the
    participating joints) and the object."""
    return {
        "plan": {"t": plan.t.copy(), "phi_r": plan.phi.copy(), "m_r": plan.torque.copy(),
                 "k_pc": plan.k_pc.copy(), "k_pde": plan.k_pde.copy(), "k_max": plan.k_max,
                 "participating_joints": np.array(part_joints)},
        "object": object_info(obj),
    }


def object_info(obj) -> dict:
    """What the infos and the evaluation records say of an object."""
    return {"radius": obj.radius, "position": tuple(obj.position), "mass": obj.mass,
            "stiffness": obj.stiffness, "static_friction": obj.static_friction}
