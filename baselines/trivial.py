"""Trivial policies, which a sound reward and success criterion must score at nothing: uniform
random actions, constant actions at 0, -1 and +1, and bang-bang (-1 and +1 alternating)."""

from __future__ import annotations

import numpy as np


class Constant:
    def __init__(self, env, value):
        self.a = np.full(env.action_space.shape, value, np.float32)

    def predict(self, obs, **_):
        return self.a, None


class Alternating:
    """-1 on even samples, +1 on odd ones (the time index of the observation)."""

    def __init__(self, env):
        u = env.unwrapped
        self.time, self.k_max, self.shape = u.obs_slices["time"], u.k_max, env.action_space.shape

    def predict(self, obs, **_):
        k = int(round(float(obs[self.time][0]) * self.k_max))
        return np.full(self.shape, 1.0 if k % 2 else -1.0, np.float32), None


class Uniform:
    """Uniform random actions, from the action space's own RNG (seeded per episode)."""

    def __init__(self, env):
        self.space = env.action_space

    def predict(self, obs, **_):
        return self.space.sample(), None


# each builds a policy with SB3's predict from the env
TRIVIAL = {
    "uniform-random": Uniform,
    "all-zero": lambda env: Constant(env, 0.0),
    "all-minus-one": lambda env: Constant(env, -1.0),
    "all-plus-one": lambda env: Constant(env, 1.0),
    "bang-bang": Alternating,
}
