"""Residual actions: the agent corrects the Petri net's references instead of replacing them.

`ResidualActionWrapper(env, scale)` runs the paper's coordination (`PetriNetCoordination`) on
every observation and sends the env `petri_action + scale * agent_action`. The agent's action
space is FluidGrip's own, Box(-1, 1); at zero output the env gets the Petri net's action
exactly, so a residual policy starts from the paper's coordination and learns what to change
(a common way to improve on a good scripted controller). With `scale` 0.25 the agent can move
each reference by a quarter of its action range: 0.25 x 2 x the joint's stroke, or
0.25 x 2 x 2 M_grasp.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from fluidgrip_env.policies.scripted import PetriNetCoordination

DEFAULT_SCALE = 0.25


class ResidualActionWrapper(gym.Wrapper):
    def __init__(self, env, scale: float = DEFAULT_SCALE):
        super().__init__(env)
        if (isinstance(scale, bool) or not isinstance(scale, (int, float))
                or not math.isfinite(scale) or not 0.0 < scale <= 2.0):
            raise ValueError(f"residual scale must be a number in (0, 2], got {scale!r}")
        self.scale = float(scale)
        self.base = PetriNetCoordination(env)
        self._obs = None
        self._start = True

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.base.reset(info)
        self._obs, self._start = obs, True
        return obs, info

    def base_action(self) -> np.ndarray:
        """The Petri net's action for the last observation (what a zero residual sends)."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a, _ = self.base.predict(self._obs, episode_start=np.array([self._start]))
        return a

    def step(self, action):
        r = np.asarray(action, dtype=np.float64)
        if r.shape != self.action_space.shape or not np.isfinite(r).all():
            raise ValueError(f"residual action must be {self.action_space.shape} finite numbers "
                             f"(range [-1, 1]), got {action!r}")
        base = self.base_action()
        self._start = False
        obs, reward, terminated, truncated, info = self.env.step(base + self.scale * r)
        self._obs = obs
        return obs, reward, terminated, truncated, info
