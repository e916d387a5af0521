"""The registered env ids and the parameters each one runs with.

An id's results never change (Gymnasium's rule): a change of results is a new id, and the old
ids stay registered for reproducing old results. An id is the defaults (`GripperParams()`, which
are FluidGrip-v4's) with its changes applied; docs/model.md gives the reasons and figures.
"""

from __future__ import annotations

import dataclasses

from fluidgrip_env.params import DEG, GripperParams

# FluidGrip-v5: the distal joints hold their posture while a finger presses,
# a pressing joint's open valve is not read as contact loss, the position loop integrates inside
# its tolerance, and the gains and pads calibrated with them (benchmarks/candidates/)
V5_CHANGES = {
    "plan.hold": ("torque", "posture"),
    "detection.blank_open_valve": True,
    "detection.on_torque": (0.0059, 0.00197),
    "controller.position_integral_gain": 2.46,
    "controller.angle_tolerance": 3.37 * DEG,
    "controller.position_flow_gain": 0.616,
    "controller.position_keep_open": 0.512,
    "controller.flow_gain": 1.18,
    "controller.keep_open": 0.991,
    "controller.integral_gain": 0.936,
    "controller.reverse_ratio": 1.2,
    "controller.torque_weight": 1.74,
    "controller.torque_tolerance_rel": 0.299,
    "controller.position_torque_limit": 1.86,
    "controller.torque_overshoot": 25.8 * DEG,
    "contact.pad_stiffness": 554.0,
    "contact.pad_friction": 0.922,
}


# FluidGrip-v6: v5's structure at a sample time of 0.1 s (the paper leaves t_a open; the RK4 step
# stays v5's), with the global gains and pads refitted there to the per-kind yardsticks and the
# grasp (scripts/fit_yardsticks.py trial 2758, scored on held-out objects and noise seeds by
# scripts/bench_candidates.py; docs/model.md, section 2)
V6_CHANGES = {
    "plan.hold": ("torque", "posture"),
    "detection.blank_open_valve": True,
    "detection.on_torque": (0.00435, 0.00145),
    "controller.position_integral_gain": 0.142,
    "controller.angle_tolerance": 0.0576,  # rad (3.3 deg)
    "controller.position_flow_gain": 1.76,
    "controller.position_keep_open": 0.724,
    "controller.flow_gain": 1.31,
    "controller.keep_open": 0.903,
    "controller.integral_gain": 0.0878,
    "controller.reverse_ratio": 1.36,
    "controller.torque_weight": 1.08,
    "controller.torque_tolerance_rel": 0.188,
    "controller.position_torque_limit": 1.42,
    "controller.torque_overshoot": 0.578,  # rad (33.1 deg)
    "contact.pad_stiffness": 190.0,
    "contact.pad_friction": 0.903,
    "sim.sample_time": 0.1,
    "sim.substeps": 64,
}


# FluidGrip-v7's structure on v6's (docs/model.md, "FluidGrip-v7"): in free motion the position
# loop delivers the volume model's stroke (flow gain 1: the model is exact there), each valve's
# pulse sized to its own joint (pulse width modulation, a shortest pulse of 5 % of the sample),
# the bumpless one-sided posture hold with its guarded approach, the explicit release, and a
# hold criterion with one sample of slack at 0.1 s
V7_STRUCTURE = {
    "controller.free_flow_gain": 1.0,
    "controller.valve_min_duty": 0.05,
    "controller.bumpless_hold": True,
    "controller.release_band": 0.04,
    "metrics.hold_slack": 0.1,
}
# FluidGrip-v7: the structure with its gains calibrated on the worst case over the +-10 %
# stencil (scripts/fit_robustness.py; docs/calibration.md)
V7_GAINS = {
    "controller.angle_tolerance": 0.075,  # rad (4.3 deg)
    "controller.free_flow_gain": 1.1,
    "controller.position_flow_gain": 1.06,
    "controller.position_keep_open": 0.968,
    "controller.flow_gain": 0.868,
    "controller.keep_open": 1.1,
    "controller.integral_gain": 0.121,
    "controller.position_integral_gain": 0.122,
    "controller.reverse_ratio": 1.89,
    "controller.torque_weight": 1.08,
    "controller.torque_tolerance": (0.000731, 0.000244),
    "controller.torque_tolerance_rel": 0.258,
    "controller.torque_volume": (1.79e-06, 3.7e-06),
    "controller.position_torque_limit": 1.95,
    "controller.torque_overshoot": 0.366,  # rad (21.0 deg)
    "controller.valve_min_duty": 0.0317,
}
# FluidGrip-v7's press and release: Table I's phase-2 press M_hold a fifth of the planned M_grasp,
# and a torque reference counts as zero below the lower edge of that press's tolerance band,
# 0.2 (1 - torque_tolerance_rel 0.258) = 0.148 of M_grasp: a reference nudged by a few percent of
# M_grasp is then read neither as a press nor as a release (docs/calibration.md)
V7_PRESS = {
    "proximal.hold_torque": 0.01,   # N m: 0.2 of the planned M_grasp 0.05
    "distal.hold_torque": 0.00375,  # N m: 0.2 of 0.019
    "controller.release_band": 0.14,
}
V7_CHANGES = {**V6_CHANGES, **V7_STRUCTURE, **V7_GAINS, **V7_PRESS}


# "proximal.field" and "distal.field" change that joint of every finger (FingerParams.joints)
JOINTS = {"proximal": 0, "distal": 1}


def with_changes(changes: dict, base: GripperParams | None = None) -> GripperParams:
    """`base` (default: the defaults) with `changes` applied: {"group.field": value}, a list
    standing for a tuple (`JOINTS` name a joint of every finger); an unknown group or field is
    refused in one line."""
    base = base or GripperParams()
    groups: dict[str, dict] = {}
    joints: dict[int, dict] = {}
    for key, value in changes.items():
        group, _, name = str(key).partition(".")
        if group in JOINTS:
            if name not in {f.name for f in dataclasses.fields(base.fingers[0].joints[0])}:
                raise ValueError(f"a joint's change must name one of JointParams' fields, got "
                                 f"{key!r}")
            joints.setdefault(JOINTS[group], {})[name] = value
            continue
        sub = getattr(base, group, None) if name else None
        if not dataclasses.is_dataclass(sub) or name not in {f.name for f in
                                                              dataclasses.fields(sub)}:
            raise ValueError(f"a parameter change must name 'group.field' of GripperParams, "
                             f"got {key!r}")
        groups.setdefault(group, {})[name] = tuple(value) if isinstance(value, list) else value
    out = dataclasses.replace(base, **{g: dataclasses.replace(getattr(base, g), **kv)
                                       for g, kv in groups.items()})
    if joints:
        fingers = tuple(dataclasses.replace(f, joints=tuple(
            dataclasses.replace(j, **joints.get(i, {})) for i, j in enumerate(f.joints)))
            for f in out.fingers)
        out = dataclasses.replace(out, fingers=fingers)
    return out


# each id's changes on the defaults, oldest first
CHANGES = {"FluidGrip-v4": {}, "FluidGrip-v5": V5_CHANGES, "FluidGrip-v6": V6_CHANGES,
           "FluidGrip-v7": V7_CHANGES}
PARAMS = {env_id: with_changes(changes) for env_id, changes in CHANGES.items()}
ENV_IDS = tuple(PARAMS)
LATEST = ENV_IDS[-1]


def episode_steps(params: GripperParams) -> int:
    """The plan's samples: an id's TimeLimit, and the one to pass to `gym.make` with `params`
    of another sample time (70 at 50 ms, 35 at 0.1 s)."""
    return round(params.plan.duration / params.sim.sample_time)


def with_time_limit(env_kwargs: dict) -> dict:
    """`gym.make` kwargs whose TimeLimit is their own `params`' plan (the id's TimeLimit is its
    own params'), unless they name `max_episode_steps` themselves (params that are not
    GripperParams are left to the env, which refuses them in one line)."""
    if not isinstance(env_kwargs.get("params"), GripperParams):
        return dict(env_kwargs)
    return {"max_episode_steps": episode_steps(env_kwargs["params"])} | env_kwargs


def params_of(env_id: str) -> GripperParams:
    """The parameters `env_id` runs with; an unknown id is refused in one line."""
    if env_id not in PARAMS:
        raise ValueError(f"env id must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    return PARAMS[env_id]
