"""Scripted coordination policies with the SB3 `predict` interface.

Both read only the observation (time index, detected contacts) and the plan known in advance:
- `NoCoordination`: w_s = w_r, the uncoordinated plan;
- `PetriNetCoordination`: the paper's low-level finger coordination, the Fig. 2 Petri net on the
  detected contacts and the Table I modification of the plan.
A batch of observations (from a VecEnv) gets one Petri net per row; a row whose time index is 0,
or whose `episode_start` is set, starts a new episode.
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.compiled import aot
from fluidgrip_env.coordination import GraspPetriNet
from fluidgrip_env.policies.phase import make_modifier


class _ScriptedPolicy:
    def __init__(self, env):
        u = env.unwrapped if hasattr(env, "unwrapped") else env
        self.env = u
        self.plan = u.plan
        self.slices = u.obs_slices
        self.k_max = u.k_max
        self.part_joints = u.part_joints
        self.part_fingers = u.part_fingers
        self.observation_space = u.observation_space
        self.action_space = u.action_space
        self._states: dict = {}

    def reset(self, info: dict | None = None) -> None:
        """Start a new episode; `info` is the reset info (its plan must match the env's)."""
        if info is not None and "plan" in info:
            if not np.array_equal(info["plan"]["phi_r"], self.plan.phi):
                raise ValueError("the reset info's plan differs from the env this policy was "
                                 "built for")
        self._states = {}

    def _k(self, obs) -> int:
        return int(round(float(obs[self.slices["time"]][0]) * self.k_max))

    def _act_one(self, obs, row: int, start: bool) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim == 1:
            start = bool(episode_start[0]) if episode_start is not None else False
            return self._act_one(obs, 0, start), state
        starts = (np.zeros(len(obs), bool) if episode_start is None
                  else np.asarray(episode_start, bool))
        acts = np.stack([self._act_one(o, i, bool(starts[i])) for i, o in enumerate(obs)])
        return acts, state


class NoCoordination(_ScriptedPolicy):
    """The plan itself: w_s[k] = w_r[k]."""

    name = "no-coordination"

    def _act_one(self, obs, row, start):
        k = min(self._k(obs), self.k_max - 1)
        q = self.part_joints
        return self.env.reference_to_action(self.plan.phi[k, q], self.plan.torque[k, q])


class PetriNetCoordination(_ScriptedPolicy):
    """The paper's low-level finger coordination (Fig. 2 Petri net + Table I)."""

    name = "petri-net"

    def _new(self):
        return GraspPetriNet(len(self.part_fingers), choose=aot.pick), make_modifier(self.env)

    def _act_one(self, obs, row, start):
        k = self._k(obs)
        if start or k == 0 or row not in self._states:
            self._states[row] = self._new()
        net, mod = self._states[row]
        contact = obs[self.slices["contact"]][self.part_fingers] > 0.5
        phases = net.step(contact, k)
        phi_s, m_s = mod.reference(k, phases)
        return self.env.reference_to_action(phi_s, m_s)

    def phases(self, row: int = 0) -> np.ndarray:
        return self._states[row][0].phase.copy()


class PetriNetPhases(_ScriptedPolicy):
    """The Petri net alone, for `PhaseActionWrapper`: outputs phase - 1 per finger."""

    name = "petri-net-phases"

    def _act_one(self, obs, row, start):
        k = self._k(obs)
        if start or k == 0 or row not in self._states:
            self._states[row] = GraspPetriNet(len(self.part_fingers), choose=aot.pick)
        contact = obs[self.slices["contact"]][self.part_fingers] > 0.5
        return self._states[row].step(contact, k) - 1
