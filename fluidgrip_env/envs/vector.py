"""FluidGripVectorEnv: many FluidGrip-v3 envs stepped as one batch.

The steps of all envs run in one compiled loop (`episode.step_rows`, or `step_rows_threaded` on
numba's threads) over the function that FluidGripEnv.step calls once (`episode.step_sample`:
references, closed-loop sample, monitor, criteria, reward terms, observation); only the infos
are assembled here, as numpy over the batch. Everything else (validation, plan, reset, the
episode's metrics) is the single env's own code: the vector env holds one FluidGripEnv per row
and writes a row's state back into it at the episode's end. Each row gives exactly what
`gym.make_vec("FluidGrip-v3", n, vectorization_mode="sync")` gives: observations, rewards,
terminations, truncations and infos, bit for bit (tested).
"""

from __future__ import annotations

import os
from typing import Any

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fluidgrip_env.closed_loop import FAILURES
from fluidgrip_env.envs import episode as E
from fluidgrip_env.envs.fluidgrip import FluidGripEnv
from fluidgrip_env.params import check_integer
from fluidgrip_env.plant.layout import O_X, O_Y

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
    """`num_envs` FluidGrip-v3 envs in one batch (Gymnasium's vector API, next-step autoreset).

    ## Spaces
    `single_observation_space` and `single_action_space` are FluidGrip-v3's; the batched spaces
    add a leading `num_envs` axis.

    ## Rewards, episode end, info
    As FluidGrip-v3 (see its docstring), per row; each episode is truncated after
    `max_episode_steps` samples (the registration's TimeLimit, 70) or at the plan's end,
    whichever comes first. Infos follow Gymnasium's
    vector convention: every key holds an array over the envs and `_key` marks the rows that
    have it; a row reset by autoreset carries the reset info (`plan`, `object`) instead of the
    step info, one that ends its episode also the episode's criteria.

    ## Arguments
    | Parameter           | Type | Default | Description                                       |
    |---------------------|------|---------|---------------------------------------------------|
    | `num_envs`          | int  | 1       | rows of the batch                                 |
    | `max_episode_steps` | int  | 70      | truncation                                        |
    | `num_threads`       | int  | 1       | threads the rows are stepped on (numba's, at most |
    |                     |      |         | `numba.config.NUMBA_NUM_THREADS`); 1: no threads, |
    |                     |      |         | the default: faster than a SyncVectorEnv at any   |
    |                     |      |         | host load, where all cores are not when one is    |
    |                     |      |         | busy (benchmarks/vector_threads.md).              |
    |                     |      |         | Results do not depend on it. A child process      |
    |                     |      |         | forked after its parent stepped on threads steps  |
    |                     |      |         | on one (numba's OpenMP layer cannot run there)    |
    | every FluidGrip-v3 argument | |     | the same for all rows; not `render_mode`, and     |
    |                     |      |         | `integrator` only "rk4"                           |

    `reset(seed=s)` seeds row i with s + i (a list of seeds, one per row, also works), as
    SyncVectorEnv does; `options` go to every row. `envs[i]` is row i's FluidGripEnv: its
    configuration, its RNG, and its state as of the row's last reset or episode end (in between,
    the batch arrays hold the state).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int = 70,
                 num_threads: int = 1, **env_kwargs):
        num_envs = check_integer("num_envs", num_envs, 1, 100000)
        max_episode_steps = check_integer("max_episode_steps", max_episode_steps, 1, 100000)
        cores = numba.config.NUMBA_NUM_THREADS
        self.num_threads = check_integer("num_threads", num_threads, 1, cores)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("render_mode must be None for FluidGripVectorEnv (render single "
                             "envs: gym.make('FluidGrip-v3', render_mode='rgb_array'))")
        if env_kwargs.get("integrator", "rk4") != "rk4":
            raise ValueError(f"integrator must be 'rk4' for FluidGripVectorEnv, got "
                             f"{env_kwargs['integrator']!r}")
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.envs = [FluidGripEnv(**env_kwargs) for _ in range(self.num_envs)]
        e = self.envs[0]
        # an episode ends at the TimeLimit or with the plan, whichever comes first (as the
        # single env wrapped in TimeLimit)
        self._episode_end = min(self.max_episode_steps, e.k_max)
        self.single_observation_space = e.observation_space
        self.single_action_space = e.action_space
        self.observation_space = batch_space(e.observation_space, self.num_envs)
        self.action_space = batch_space(e.action_space, self.num_envs)
        self.render_mode = None
        B = self.num_envs

        def rows_of(a):
            return np.zeros((B, *a.shape), a.dtype)

        # per-row state: the single env's StepState, one row per env; the rows' histories are
        # not recorded (a table without rows), and the observations are the batch's own
        one = e.step_state
        rows = {name: np.zeros((B, *a.shape), a.dtype) for name, a in one._asdict().items()}
        rows["hist"] = np.zeros((0, one.hist.shape[1]))
        self._batch = E.StepState(**rows)
        b = self._batch
        self._X, self._O, self._EP, self._obs = b.x, b.O, b.ep, b.obs
        self._NOISE_PHI, self._NOISE_P = b.noise_phi, b.noise_p
        self._PHASE, self._REACHED, self._FLAGS = b.phase, b.reached, b.flags
        self._started = False

    # ----------------------------------------------------------------- rows <-> single envs
    # what a row carries from one sample to the next (the rest is scratch, written before it
    # is read, or the sample's own input)
    CARRIED = ("x", "cs", "O", "ep", "phase", "reached", "k_sp", "flags", "queue", "prev")

    def _load_row(self, i: int) -> None:
        """Copy row i's state from its FluidGripEnv just after that env's reset."""
        one = self.envs[i].step_state
        for name in self.CARRIED:
            getattr(self._batch, name)[i] = getattr(one, name)

    def _store_row(self, i: int) -> None:
        """Write row i's state back into its FluidGripEnv (what `episode_metrics` reads)."""
        one = self.envs[i].step_state
        for name in self.CARRIED:
            getattr(one, name)[...] = getattr(self._batch, name)[i]

    def _reset_rows(self, rows, seeds, options, infos) -> dict:
        for i in rows:
            obs, info = self.envs[i].reset(seed=seeds[i], options=options)
            self._load_row(i)
            self._obs[i] = obs
            infos = self._add_info(infos, info, i)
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
        self._obs[:] = 0.0
        infos = self._reset_rows(range(self.num_envs), seeds, options, {})
        self._autoreset = np.zeros(self.num_envs, bool)
        self._started = True
        return self._obs.copy(), infos

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        B = self.num_envs
        a = np.asarray(actions)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise ValueError(f"actions must be real numbers, got dtype {a.dtype}")
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite (no NaN or inf); accepted range [-1, 1], "
                             "finite values outside it are clipped")
        # checked here, before any row steps; the compiled step clips each row itself
        infos: dict[str, Any] = {}
        rewards = np.zeros(B)
        terminated = np.zeros(B, bool)
        reset_rows = np.flatnonzero(self._autoreset)
        active = ~self._autoreset
        if reset_rows.size:
            infos = self._reset_rows(reset_rows, [None] * B, None, infos)
        rows = np.flatnonzero(active)
        if rows.size:
            infos = self._step_rows(rows, a[rows], rewards, terminated, infos)
        truncated = active & (self._EP[:, E.E_K] >= self._episode_end)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _step_rows(self, rows, a, rewards, terminated, infos):
        e = self.envs[0]
        N, n = e.N, e.n
        if e.noise[0] > 0.0 or e.noise[1] > 0.0:
            for i in rows:
                g = self.envs[i].np_random
                self._NOISE_PHI[i] = g.normal(0.0, e.noise[0], N)
                self._NOISE_P[i] = g.normal(0.0, e.noise[1], N)
        a = np.ascontiguousarray(a)
        if self.num_threads > 1 and not _threads_forbidden:
            _threads_used()
            before = numba.get_num_threads()  # numba's setting is the caller's: put it back
            numba.set_num_threads(self.num_threads)
            try:
                E.step_rows_threaded(rows, a, *self._batch, *e.step_tables)
            finally:
                numba.set_num_threads(before)
        else:
            E.step_rows(rows, a, self._batch, e.step_tables)
        ep = self._EP[rows]
        fail = ep[:, E.E_OK] < 0.5
        terminated[rows] = fail
        rewards[rows] = ep[:, E.E_REWARD]
        # infos: the keys FluidGripEnv.step returns, as SyncVectorEnv would batch them
        infos = self._put(infos, "object_position", rows, ep[:, E.E_OBJ_X:E.E_OBJ_Y + 1], (2,),
                          np.float64)
        infos = self._put(infos, "true_contact", rows, self._FLAGS[rows, 1], (n,), bool)
        infos = self._put(infos, "contact", rows, self._FLAGS[rows, 0], (n,), bool)
        infos = self._put(infos, "phase", rows, self._PHASE[rows], (self._PHASE.shape[1],),
                          np.int64)
        infos = self._put(infos, "u_p", rows, ep[:, E.E_UP], (), np.float64)
        infos = self._put(infos, "u_v", rows, ep[:, E.NE_SCALARS:E.NE_SCALARS + N], (N,),
                          np.float64)
        rt = infos.get("reward_terms", {})
        for j, t in enumerate(E.TERMS):
            rt = self._put(rt, t, rows, ep[:, E.E_TERMS + j], (), np.float64)
        infos["reward_terms"] = rt
        infos["_reward_terms"] = self._mask(infos, "_reward_terms", rows)
        infos = self._put_metrics(infos, rows, ep)
        done_rows = rows[(ep[:, E.E_K] >= self._episode_end) | fail]
        for i in done_rows:
            self._store_row(i)
            if terminated[i]:
                infos = self._add_info(infos, {"failure": FAILURES[float(ep[i, E.E_OK])]}, i)
        return infos

    def _put_metrics(self, infos, rows, ep):
        """FluidGripEnv.episode_metrics for every stepped row, as arrays over the rows."""
        e = self.envs[0]
        crit = e.task.batch_criteria(ep, self._REACHED[rows], self._O[rows][:, [O_X, O_Y]])
        for key, (values, dtype) in crit.items():
            infos = self._put(infos, key, rows, values, (), dtype)
        return infos

    def _mask(self, infos, key, rows):
        m = infos.get(key)
        if m is None:
            m = np.zeros(self.num_envs, bool)
        m[rows] = True
        return m

    def _put(self, infos, key, rows, values, shape, dtype):
        arr = infos.get(key)
        if arr is None:
            arr = np.zeros((self.num_envs, *shape), dtype)
        arr[rows] = values
        infos[key] = arr
        infos["_" + key] = self._mask(infos, "_" + key, rows)
        return infos

    def close_extras(self, **kwargs):
        for e in self.envs:
            e.close()

    def __repr__(self) -> str:
        return f"FluidGripVectorEnv(num_envs={self.num_envs})"


__all__ = ["FluidGripVectorEnv"]
