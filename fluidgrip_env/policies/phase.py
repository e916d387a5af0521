"""Phase actions: the agent picks one of the five grasp phases per finger, the env applies Table I.

`PhaseActionWrapper(env)` turns FluidGrip's reference action into `MultiDiscrete([5] * n)`
(value v means phase v + 1 for participating finger i); the wrapper keeps the key times of Table I
(k_RC, k_SP3, k_EQ, k_SP5) and converts the phases into w_s = (phi_s, M_s) with the same
`TrajectoryModifier` the Petri-net baseline uses. Phases need not follow the Petri net: a learned
agent may choose any sequence (e.g. release early); the env's monitor still reports the phases that
the detected contacts imply.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fluidgrip_env.coordination import TrajectoryModifier


def make_modifier(env) -> TrajectoryModifier:
    """Table I for the participating joints of a FluidGripEnv (unwrapped)."""
    u = env.unwrapped
    q = u.part_joints
    joints = u.params.joints()
    finger_index = {int(f): i for i, f in enumerate(u.part_fingers)}
    finger_of = np.array([finger_index[int(f)] for f in u.packed.finger_of[q]])
    return TrajectoryModifier(
        u.plan.phi[:, q], u.plan.torque[:, q], u.plan.k_pc[q], u.plan.k_pde[q],
        np.array([joints[i].hold_torque for i in q]),
        np.array([joints[i].release_torque for i in q]), finger_of)


class PhaseActionWrapper(gym.ActionWrapper):
    def __init__(self, env):
        super().__init__(env)
        self.modifier = make_modifier(env)
        self.action_space = spaces.MultiDiscrete([5] * len(env.unwrapped.part_fingers))

    def reset(self, **kwargs):
        self.modifier.reset()
        return self.env.reset(**kwargs)

    def action(self, action):
        a = np.asarray(action)
        if a.shape != self.action_space.shape or not np.issubdtype(a.dtype, np.integer) \
                or np.any(a < 0) or np.any(a > 4):
            raise ValueError(f"phase action must be {self.action_space.shape} integers in 0..4 "
                             f"(phase 1..5), got {action!r}")
        u = self.env.unwrapped
        return phase_action(u, self.modifier, u.k, a)


def phase_action(env, modifier: TrajectoryModifier, k: int, phases) -> np.ndarray:
    """The env action for phases v + 1 (`phases`: values 0..4, one per participating finger)
    at sample k: Table I's w_s from `modifier`, mapped by the unwrapped FluidGrip `env`."""
    phi_s, m_s = modifier.reference(k, np.asarray(phases) + 1)
    return env.reference_to_action(phi_s, m_s)
