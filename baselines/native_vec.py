"""The native vector env (`FluidGripVectorEnv`) as stable-baselines3's VecEnv, for training.

`NativeVecEnv` steps all rows in one compiled call and gives SB3 what its DummyVecEnv of
`gym.make` envs gives: a row whose episode ended is reset within the same step (Gymnasium's
`reset_mask`), its last observation in `info["terminal_observation"]`, `TimeLimit.truncated`,
the episode's criteria (`is_success`, ...) and rewards as float32. The agent's action interfaces
are VecEnv wrappers over it, one Petri net or Table I modifier per row: `VecPhaseActions`
(`PhaseActionWrapper`'s) and `VecResidualActions` (`ResidualActionWrapper`'s). A row's
observations, rewards and ends are those of the single env behind the same wrapper, bit for bit
(tests/test_native_vec.py), so a run trains the same weights on either (`fluidgrip train --vec`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from fluidgrip_env.policies.phase import make_modifier, phase_action
from fluidgrip_env.task import CRITERIA
from fluidgrip_env.versions import with_time_limit


class NativeVecEnv(VecEnv):
    """`num_envs` rows of `env_id` (its registered parameters and TimeLimit) as an SB3 VecEnv."""

    def __init__(self, env_id: str, num_envs: int, **env_kwargs):
        self.proto = gym.make(env_id, **env_kwargs).unwrapped  # plan and spaces for the wrappers
        # the registration's TimeLimit, or that of the params' own plan (versions.with_time_limit)
        self.venv = gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point",
                                 **with_time_limit(env_kwargs))
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions = None

    def reset(self):
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = [dict(o) for o in self._options if o]
        if options and (len(options) != self.num_envs
                        or any(o != options[0] for o in options)):
            raise ValueError("the native vector env's rows take one set of reset options: "
                             "set_options(dict), not one per row")
        obs, infos = self.venv.reset(seed=seeds, options=options[0] if options else None)
        self.reset_infos = [self._row(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(dones)
        for i in ended:
            out[i] = {k: infos[k][i] for k in CRITERIA if infos.get("_" + k, [False])[i]}
            if infos.get("_failure", np.zeros(self.num_envs, bool))[i]:
                out[i]["failure"] = infos["failure"][i]
            out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            out[i]["terminal_observation"] = obs[i].copy()
        if ended.size:
            obs, reset = self.venv.reset(options={"reset_mask": dones})
            for i in ended:
                self.reset_infos[i] = self._row(reset, i)
        return obs, rewards.astype(np.float32), dones, out

    @classmethod
    def _row(cls, infos: dict, i: int) -> dict:
        """Row i of Gymnasium's batched infos (`_key` masks, nested dicts)."""
        return {k: cls._row(v, i) if isinstance(v, dict) else v[i] for k, v in infos.items()
                if not k.startswith("_") and ("_" + k not in infos or infos["_" + k][i])}

    def close(self) -> None:
        self.venv.close()
        self.proto.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.proto, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name, value, indices=None) -> None:
        raise AttributeError("the native vector env's rows share one configuration: make "
                             "another env instead of setting attributes on rows")

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise AttributeError(f"the native vector env has no per-row {method_name}()")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._get_indices(indices))

    def get_images(self):
        raise NotImplementedError("the native vector env does not render")


class _RowActions(VecEnvWrapper):
    """Turns the agent's batch of actions into the env's, row by row, from the last raw
    observations; a row starts a new episode where it was reset."""

    def __init__(self, venv: NativeVecEnv, action_space):
        super().__init__(venv, action_space=action_space)
        self.proto = venv.proto
        self._obs = None
        self._start = np.ones(venv.num_envs, bool)

    def reset(self):
        self._obs = self.venv.reset()
        self._start[:] = True
        self._started()
        return self._obs

    def _started(self) -> None:
        """Hook: the rows in self._start begin an episode."""

    def step_async(self, actions) -> None:
        self.venv.step_async(self.env_actions(actions))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs, self._start = obs, dones.copy()
        self._started()
        return obs, rewards, dones, infos

    def env_actions(self, actions) -> np.ndarray:
        raise NotImplementedError


class VecResidualActions(_RowActions):
    """`ResidualActionWrapper` over the rows: the env gets petri + scale * action."""

    def __init__(self, venv: NativeVecEnv, scale: float):
        from fluidgrip_env.policies.residual import ResidualActionWrapper
        from fluidgrip_env.policies.scripted import PetriNetCoordination

        ResidualActionWrapper(venv.proto, scale)  # checks the scale as the single env does
        super().__init__(venv, venv.action_space)
        self.scale = float(scale)
        self.base = PetriNetCoordination(venv.proto)

    def env_actions(self, actions) -> np.ndarray:
        r = np.asarray(actions, dtype=np.float64)
        shape = (self.num_envs, *self.action_space.shape)
        if r.shape != shape or not np.isfinite(r).all():
            raise ValueError(f"residual actions must be {shape} finite numbers (range [-1, 1]), "
                             f"got shape {r.shape}")
        base, _ = self.base.predict(self._obs, episode_start=self._start)
        return base + self.scale * r


class VecPhaseActions(_RowActions):
    """`PhaseActionWrapper` over the rows: phase v + 1 per participating finger, Table I."""

    def __init__(self, venv: NativeVecEnv):
        n = len(venv.proto.part_fingers)
        super().__init__(venv, spaces.MultiDiscrete([5] * n))
        self.modifiers = [make_modifier(venv.proto) for _ in range(venv.num_envs)]
        self._k = np.zeros(venv.num_envs, np.int64)

    def _started(self) -> None:
        for i in np.flatnonzero(self._start):
            self.modifiers[i].reset()
        self._k[self._start] = 0

    def env_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (self.num_envs, *self.action_space.shape) \
                or not np.issubdtype(a.dtype, np.integer) or np.any(a < 0) or np.any(a > 4):
            span = f" in [{a.min()}, {a.max()}]" if a.size and a.dtype.kind in "iuf" else ""
            raise ValueError(f"phase actions must be {(self.num_envs, *self.action_space.shape)}"
                             f" integers in 0..4, got {a.dtype} of shape {a.shape}{span}")
        env_a = np.empty((self.num_envs, *self.venv.action_space.shape), np.float32)
        for i in range(self.num_envs):
            env_a[i] = phase_action(self.proto, self.modifiers[i], int(self._k[i]), a[i])
        self._k += 1
        return env_a


def native_vec_env(env_id: str, num_envs: int, seed: int, action_mode: str = "reference",
                   residual_scale: float | None = None, **env_kwargs) -> VecEnv:
    """The training VecEnv of `fluidgrip train --vec native`: `num_envs` rows seeded seed,
    seed + 1, ... (as make_vec_env seeds its envs), behind the action mode's wrapper and SB3's
    VecMonitor (the episode returns and lengths SB3 logs)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from fluidgrip_env.baselines.wrapping import ACTION_MODES
    from fluidgrip_env.policies.residual import DEFAULT_SCALE

    if action_mode not in ACTION_MODES:
        raise ValueError(f"--action-mode must be one of {ACTION_MODES}, got {action_mode!r}")
    venv = NativeVecEnv(env_id, num_envs, **env_kwargs)
    venv.seed(seed)
    if action_mode == "phase":
        venv = VecPhaseActions(venv)
    elif action_mode == "residual":
        venv = VecResidualActions(venv, DEFAULT_SCALE if residual_scale is None
                                  else residual_scale)
    return VecMonitor(venv)
