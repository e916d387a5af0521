"""The grasping task on top of the simulation: reward weights, the planned hold, a good grasp.

`GraspTask` holds what the env's reward and success depend on besides the plant: the reward
weights (`reward_weights`, defaults below), the planned hold (the samples at the full grasp
torque), each participating finger's planned grasp torque sum, and the hold tolerance and
movement bound of a good grasp (`MetricParams`). The compiled step reads them as one table
(`table`, `episode.W_*`); `criteria` reads the episode's figures back (`metrics`).
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.envs import episode as E
from fluidgrip_env.metrics import batch_criteria, episode_criteria
from fluidgrip_env.params import check_range

REWARD_DEFAULTS = {
    "deviation": 0.05, "valve": 0.01, "pump": 0.05, "movement": 10.0,
    "grasp": 5.0, "hold": 0.2, "release": 5.0,
}


def reward_weights_of(reward_weights: dict | None) -> dict:
    """The defaults with `reward_weights` applied; every key known, every weight in
    [0, 1e6] (one-line errors otherwise)."""
    weights = dict(REWARD_DEFAULTS)
    if reward_weights is not None:
        unknown = set(reward_weights) - set(REWARD_DEFAULTS)
        if unknown:
            raise ValueError(f"unknown reward_weights key(s) {sorted(unknown)}; accepted: "
                             f"{sorted(REWARD_DEFAULTS)}")
        for k, v in reward_weights.items():
            weights[k] = check_range(f"reward_weights[{k!r}]", v, 0.0, 1e6)
    return weights


class GraspTask:
    """The task for a plan (its torques and M_grasp), the joints' fingers, the participating
    fingers, the metric parameters and the reward weights; N joints, n fingers."""

    def __init__(self, weights: dict, metric_params, plan_torque, m_grasp, finger_of,
                 part_fingers, N: int, n: int):
        self.weights = weights
        # the planned hold: samples at the full grasp torque, in every joint
        self.hold_samples = int(np.sum(np.all(plan_torque >= (1.0 - 1e-12) * m_grasp, axis=1)))
        self.move_bound = metric_params.move_bound
        mgrasp_f = [float(m_grasp[finger_of == f].sum()) for f in part_fingers]
        self.table = np.array([weights[t] for t in E.TERMS]
                              + [metric_params.hold_tolerance, self.hold_samples,
                                 metric_params.move_bound] + mgrasp_f)
        # the true-contact entries of the participating fingers in the episode array
        first_touch = E.NE_SCALARS + 2 * N
        self.touch_part = [first_touch + int(f) for f in part_fingers]
        assert all(t < first_touch + n for t in self.touch_part)

    def criteria(self, ep, reached, obj0) -> dict:
        """The episode's criteria and success (`metrics.episode_criteria`)."""
        return episode_criteria(ep, reached, obj0, self.touch_part, self.hold_samples,
                                self.move_bound)

    def batch_criteria(self, ep, reached, obj0) -> dict:
        """`criteria` for rows (`metrics.batch_criteria`)."""
        return batch_criteria(ep, reached, obj0, self.touch_part, self.hold_samples,
                              self.move_bound)
