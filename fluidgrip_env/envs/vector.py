"""FluidGripVectorEnv: many FluidGrip envs (v5, v4) stepped as one batch.

The vector env batches the single env's core: one `EnvCore` (configuration, plan, simulation,
tables, the start of an episode) and one `StepState` with a row per env. The steps of all rows
run in one compiled loop (`episode.step_rows`, or `step_rows_threaded` on numba's threads) over the
function the single env's step calls once (`episode.step_sample`: references, closed-loop
sample, monitor, criteria, reward terms, observation); the infos are the single env's entries
(`info.step_fields`, `task.batch_criteria`) as numpy over the batch. Each row has an RNG of its
own, seeded as the single env's. Each row gives exactly what
`gym.make_vec("FluidGrip-v6", n, vectorization_mode="sync")` gives: observations, rewards,
terminations, truncations and infos, bit for bit (tested).
"""

from __future__ import annotations

import os
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fluidgrip_env import task as T
from fluidgrip_env.envs import episode as E
from fluidgrip_env.envs.config import EnvConfig
from fluidgrip_env.envs.core import EnvCore, bad_action
from fluidgrip_env.envs.fluidgrip import spaces_of
from fluidgrip_env.envs.info import reset_info, step_fields
from fluidgrip_env.envs.objects import ObjectSource
from fluidgrip_env.params import check_integer
from fluidgrip_env.simulation.sample import FAILURES

# numba's GNU OpenMP threading layer terminates a forked child that starts threads once the
# parent has: in a child forked after this process stepped rows on threads, rows run on one.
_threads_started = False
_threads_forbidden = False


def _threads_used() -> None:
    global _threads_started
    _threads_started = True


def _after_fork_in_child() -> None:
    global _threads_forbidden
    _threads_forbidden = _threads_forbidden or _threads_started


os.register_at_fork(after_in_child=_after_fork_in_child)


class FluidGripVectorEnv(VectorEnv):
    """`num_envs` FluidGrip envs in one batch (Gymnasium's vector API, next-step autoreset).

    ## Spaces
    `single_observation_space` and `single_action_space` are the single env's; the batched spaces
    add a leading `num_envs` axis.

    ## Rewards, episode end, info
    As the single env (FluidGripEnv's docstring), per row; each episode is truncated after
    `max_episode_steps` samples (the registration's TimeLimit: the plan's samples) or at its end,
    whichever comes first. Infos follow Gymnasium's
    vector convention: every key holds an array over the envs and `_key` marks the rows that
    have it; a row reset by autoreset carries the reset info (`plan`, `object`) instead of the
    step info, one that ends its episode also the episode's criteria.

    ## Arguments
    | Parameter           | Type | Default | Description                                       |
    |---------------------|------|---------|---------------------------------------------------|
    | `num_envs`          | int  | 1       | rows of the batch                                 |
    | `max_episode_steps` | int, None | None | truncation (None: the plan's k_max samples)  |
    | `num_threads`       | int  | 1       | threads the rows are stepped on (numba's, at most |
    |                     |      |         | `numba.config.NUMBA_NUM_THREADS`); 1: no threads, |
    |                     |      |         | the default: faster than a SyncVectorEnv at any   |
    |                     |      |         | host load, where all cores are not when one is    |
    |                     |      |         | busy (benchmarks/vector_threads.md).              |
    |                     |      |         | Results do not depend on it. A child process      |
    |                     |      |         | forked after its parent stepped on threads steps  |
    |                     |      |         | on one (numba's OpenMP layer cannot run there)    |
    | every FluidGripEnv argument | |   | the same for all rows; not `render_mode`, and     |
    |                     |      |         | `integrator` only "rk4"                           |

    `reset(seed=s)` seeds row i with s + i (a list of seeds, one per row, also works), as
    SyncVectorEnv does; `options` go to every row, except Gymnasium's `reset_mask` (a bool
    array over the rows: only those are reset, the others keep their episodes). `core` is the
    rows' `EnvCore` (its configuration and tables; the rows' state is the batch's),
    `row_objects[i]` the object of row i's episode.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 num_threads: int = 1, **env_kwargs):
        num_envs = check_integer("num_envs", num_envs, 1, 100000)
        if max_episode_steps is not None:
            max_episode_steps = check_integer("max_episode_steps", max_episode_steps, 1, 100000)
        cores = numba.config.NUMBA_NUM_THREADS
        self.num_threads = check_integer("num_threads", num_threads, 1, cores)
        kw = dict(env_kwargs)
        if kw.pop("render_mode", None) is not None:
            raise ValueError("render_mode must be None for FluidGripVectorEnv (render single "
                             "envs: gym.make('FluidGrip-v6', render_mode='rgb_array'))")
        if kw.get("integrator", "rk4") != "rk4":
            raise ValueError(f"integrator must be 'rk4' for FluidGripVectorEnv, got "
                             f"{kw['integrator']!r}")
        self.config = config = EnvConfig(**kw)
        self.num_envs = B = int(num_envs)
        self.core = core = EnvCore(config)
        self.max_episode_steps = (core.k_max if max_episode_steps is None
                                  else int(max_episode_steps))
        self.object_source = ObjectSource(config.scenario, dict(config.random_ranges), core.sim)
        # an episode ends at the TimeLimit or with the plan, whichever comes first (as the
        # single env wrapped in TimeLimit)
        self._episode_end = min(self.max_episode_steps, core.k_max)
        self.single_action_space, self.single_observation_space = spaces_of(core)
        self.observation_space = batch_space(self.single_observation_space, B)
        self.action_space = batch_space(self.single_action_space, B)
        self.render_mode = None
        # per-row state: the core's StepState, one row per env; the rows' histories are
        # not recorded (a table without rows), and the observations are the batch's own
        one = core.state
        rows = {name: np.zeros((B, *a.shape), a.dtype) for name, a in one._asdict().items()}
        rows["hist"] = np.zeros((0, one.hist.shape[1]))
        self._batch = b = E.StepState(**rows)
        self._EP, self._obs, self._O = b.ep, b.obs, b.O
        self._NOISE_PHI, self._NOISE_P = b.noise_phi, b.noise_p
        self._PHASE, self._FLAGS = b.phase, b.flags
        self._rngs = [None] * B  # each row's generator, as a single env's np_random
        self.row_objects = [None] * B
        self._started = False

    def _rng(self, i: int, seed):
        """Row i's generator, seeded anew where `seed` is given (as gymnasium.Env.reset)."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        return self._rngs[i]

    def _row(self, i: int) -> E.StepState:
        """Row i's views of the batch (the shared history table has no rows)."""
        return E.StepState(**{name: a if name == "hist" else a[i]
                              for name, a in self._batch._asdict().items()})

    def _reset_rows(self, rows, seeds, infos) -> dict:
        for i in rows:
            rng = self._rng(i, seeds[i])
            obj = self.row_objects[i] = self.object_source.draw(rng)
            self.core.start_state(obj, self._row(i))
            infos = self._add_info(infos, reset_info(self.core.plan, self.core.part_joints, obj),
                                   i)
        return infos

    # ----------------------------------------------------------------- API
    def reset(self, *, seed=None, options: dict | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be None, an int or a list of {self.num_envs} seeds, "
                                 f"got {len(seeds)} seeds")
        for i, s in enumerate(seeds):  # every seed checked before any row is reset
            if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer))
                                  or s < 0):
                raise ValueError(f"seed[{i}] must be None or an int >= 0, got {s!r}")
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict such as {{'scenario': 3}} or None, got "
                            f"{options!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:  # Gymnasium's partial reset: only the rows where the mask is set
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},) with a True entry, got {mask!r}")
            if not self._started:
                raise RuntimeError("call reset() before a reset with a reset_mask")
        self.object_source.apply(options)
        rows = range(self.num_envs) if mask is None else np.flatnonzero(mask)
        self._obs[rows] = 0.0
        infos = self._reset_rows(rows, seeds, {})
        if mask is None:
            self._autoreset = np.zeros(self.num_envs, bool)
        else:
            self._autoreset[mask] = False
        self._started = True
        return self._obs.copy(), infos

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        B = self.num_envs
        a = self.core.action_copy(actions, self.action_space.shape, "actions")
        if not np.isfinite(a).all():
            raise ValueError(bad_action("actions"))
        # checked here, before any row steps; the compiled step clips each row itself
        infos: dict[str, Any] = {}
        rewards = np.zeros(B)
        terminated = np.zeros(B, bool)
        reset_rows = np.flatnonzero(self._autoreset)
        active = ~self._autoreset
        if reset_rows.size:
            infos = self._reset_rows(reset_rows, [None] * B, infos)
        rows = np.flatnonzero(active)
        if rows.size:
            infos = self._step_rows(rows, a[rows], rewards, terminated, infos)
        truncated = active & (self._EP[:, T.E_K] >= self._episode_end)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _step_rows(self, rows, a, rewards, terminated, infos):
        core, sim = self.core, self.core.sim
        if sim.noisy:
            for i in rows:
                sim.draw_noise(self._rngs[i], self._NOISE_PHI[i], self._NOISE_P[i])
        a = np.ascontiguousarray(a)
        if self.num_threads > 1 and not _threads_forbidden:
            _threads_used()
            before = numba.get_num_threads()  # numba's setting is the caller's: put it back
            numba.set_num_threads(self.num_threads)
            try:
                E.step_rows_threaded(rows, a, self._batch, core.tables)
            finally:
                numba.set_num_threads(before)
        else:
            E.step_rows(rows, a, self._batch, core.tables)
        ep = self._EP[rows]
        fail = ep[:, T.E_OK] < 0.5
        terminated[rows] = fail
        rewards[rows] = ep[:, T.E_REWARD]
        # infos: the single env's entries (info.step_fields), as SyncVectorEnv batches them
        for key, v in step_fields(ep, self._FLAGS[rows], self._PHASE[rows], core.N).items():
            if type(v) is dict:
                sub = infos.get(key, {})
                for t, x in v.items():
                    sub = self._put(sub, t, rows, x, (), x.dtype)
                infos[key] = sub
                infos["_" + key] = self._mask(infos, "_" + key, rows)
            else:
                infos = self._put(infos, key, rows, v, v.shape[1:], v.dtype)
        crit = T.batch_criteria(ep)
        for key, (values, dtype) in crit.items():
            infos = self._put(infos, key, rows, values, (), dtype)
        for i in rows[fail]:
            infos = self._add_info(infos, {"failure": FAILURES[float(self._EP[i, T.E_OK])]}, i)
        return infos

    def _mask(self, infos, key, rows):
        m = infos.get(key)
        if m is None:
            m = np.zeros(self.num_envs, bool)
        m[rows] = True
        return m

    def _put(self, infos, key, rows, values, shape, dtype):
        arr = infos.get(key)
        if arr is None:  # the rows without the entry: None in an object array, as Gymnasium's
            arr = (np.full((self.num_envs, *shape), None, object) if dtype is object
                   else np.zeros((self.num_envs, *shape), dtype))
        arr[rows] = values
        infos[key] = arr
        infos["_" + key] = self._mask(infos, "_" + key, rows)
        return infos

    def __repr__(self) -> str:
        return f"FluidGripVectorEnv(num_envs={self.num_envs})"


__all__ = ["FluidGripVectorEnv"]
