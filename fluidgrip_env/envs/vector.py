"""FluidGripVectorEnv: many FluidGrip-v0 envs stepped as one batch.

The compiled closed-loop samples of all envs run in one compiled loop, and so do the Petri-net
monitor (`petri.fire_rows`) and the observation encoding (`encoding.encode_rows`), the same
compiled functions FluidGripEnv calls; the rest of the bookkeeping (push impulse, accumulators,
reward terms, infos) runs as numpy over the batch, where FluidGripEnv spends Python per env.
Everything else (validation, plan, reset, the episode's metrics) is the single env's own code:
the vector env holds one FluidGripEnv per row and writes a row's state back into it at the
episode's end. Each row gives exactly what
`gym.make_vec("FluidGrip-v0", n, vectorization_mode="sync")` gives: observations, rewards,
terminations, truncations and infos, bit for bit (tested).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fluidgrip_env.closed_loop import (
    NOUT_SCALARS,
    OUT_DIRCHG,
    OUT_NVALVE,
    OUT_OK,
    OUT_QE_M,
    OUT_QE_PHI,
    OUT_UP,
    closed_loop_batch,
)
from fluidgrip_env.control.layout import control_state_size
from fluidgrip_env.coordination.petri import GRASP, PRESHAPE, REMOVAL, fire_rows
from fluidgrip_env.envs.encoding import encode_rows
from fluidgrip_env.envs.fluidgrip import FAILURE, FluidGripEnv, _check_int, closeness_to_grasp
from fluidgrip_env.params import object_array
from fluidgrip_env.plant import layout as L
from fluidgrip_env.scenarios import CM

TERMS = ("deviation", "valve", "pump", "movement", "grasp", "hold", "release")


class FluidGripVectorEnv(VectorEnv):
    """`num_envs` FluidGrip-v0 envs in one batch (Gymnasium's vector API, next-step autoreset).

    ## Spaces
    `single_observation_space` and `single_action_space` are FluidGrip-v0's; the batched spaces
    add a leading `num_envs` axis.

    ## Rewards, episode end, info
    As FluidGrip-v0 (see its docstring), per row; each episode is truncated after
    `max_episode_steps` samples (the registration's TimeLimit, 70). Infos follow Gymnasium's
    vector convention: every key holds an array over the envs and `_key` marks the rows that
    have it; a row reset by autoreset carries the reset info (`plan`, `object`) instead of the
    step info, one that ends its episode also the episode's criteria.

    ## Arguments
    | Parameter           | Type | Default | Description                                       |
    |---------------------|------|---------|---------------------------------------------------|
    | `num_envs`          | int  | 1       | rows of the batch                                 |
    | `max_episode_steps` | int  | 70      | truncation                                        |
    | every FluidGrip-v0 argument | |     | the same for all rows; not `render_mode`, and     |
    |                     |      |         | `integrator` only "rk4"                           |

    `reset(seed=s)` seeds row i with s + i (a list of seeds, one per row, also works), as
    SyncVectorEnv does; `options` go to every row. `envs[i]` is row i's FluidGripEnv: its
    configuration, its RNG, and its state as of the row's last reset or episode end (in between,
    the batch arrays hold the state).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int = 70, **env_kwargs):
        num_envs = _check_int("num_envs", num_envs, 1, 100000)
        max_episode_steps = _check_int("max_episode_steps", max_episode_steps, 1, 100000)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("render_mode must be None for FluidGripVectorEnv (render single "
                             "envs: gym.make('FluidGrip-v0', render_mode='rgb_array'))")
        if env_kwargs.get("integrator", "rk4") != "rk4":
            raise ValueError(f"integrator must be 'rk4' for FluidGripVectorEnv, got "
                             f"{env_kwargs['integrator']!r}")
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.envs = [FluidGripEnv(**env_kwargs) for _ in range(self.num_envs)]
        e = self.envs[0]
        self.single_observation_space = e.observation_space
        self.single_action_space = e.action_space
        self.observation_space = batch_space(e.observation_space, self.num_envs)
        self.action_space = batch_space(e.action_space, self.num_envs)
        self.render_mode = None
        B, N, n, d = self.num_envs, e.N, e.n, e.detection_delay
        ws = e._ws
        self._ws = {"cw": np.zeros((B, *ws.cw.shape)), "uv": np.zeros((B, N)),
                    "sc": np.zeros((B, *ws.sc.shape)), "aux": np.zeros((B, *ws.aux.shape)),
                    "stages": np.zeros((B, *ws.stages.shape)),
                    "out": np.zeros((B, *ws.out.shape))}
        self._noise_phi = np.zeros((B, N))
        self._noise_p = np.zeros((B, N))
        self._queue = np.zeros((B, d, n))
        # per-row state: the FluidGripEnv attributes that step() changes, one row per env
        self._X = np.zeros((B, L.state_size(N)))
        self._CS = np.zeros((B, control_state_size(N, n)))
        self._O = np.zeros((B, object_array(e.planned_object).size))
        self._k = np.zeros(B, np.int64)
        self._phase = np.zeros((B, len(e.part_fingers)), np.int64)
        self._reached = np.zeros((B, REMOVAL + 1), bool)  # column p: phase p reached
        self._prev_action = np.zeros((B, e.action_space.shape[0]), np.float32)
        self._obj_prev = np.zeros((B, 2))
        self._acc = {k: np.zeros(B) for k in ("q_e", "q_e_phi", "q_e_m", "n_uv", "n_up",
                                              "return")}
        self._grasped = np.zeros(B, bool)
        self._released = np.zeros(B, bool)
        self._all_touched = np.zeros(B, bool)
        self._push = np.zeros(B)
        self._push_undet = np.full(B, np.nan)  # NaN: no contact detected yet (None there)
        self._up = np.zeros(B)
        self._uv = np.zeros((B, N))
        self._touch = np.zeros((B, n))
        self._started = False

    # ----------------------------------------------------------------- rows <-> single envs
    def _load_row(self, i: int) -> None:
        """Copy row i's state from its FluidGripEnv just after that env's reset."""
        e = self.envs[i]
        self._X[i] = e._x
        self._CS[i] = e._cs
        self._O[i] = e._O
        self._k[i] = 0
        self._phase[i] = e.monitor.phase
        self._reached[i] = False
        self._reached[i, PRESHAPE] = True
        self._prev_action[i] = e._prev_action
        self._obj_prev[i] = e._obj_prev
        for k in self._acc:
            self._acc[k][i] = e._acc[k]
        self._grasped[i] = self._released[i] = self._all_touched[i] = False
        self._push[i] = 0.0
        self._push_undet[i] = np.nan
        self._up[i] = e._up
        self._uv[i] = e._uv
        self._touch[i] = e._touch
        self._queue[i] = 0.0

    def _store_row(self, i: int) -> None:
        """Write what `episode_metrics` reads back into row i's FluidGripEnv."""
        e = self.envs[i]
        e._x = self._X[i].copy()
        e._cs = self._CS[i].copy()
        e.k = int(self._k[i])
        e.monitor.phase = self._phase[i].copy()
        e.monitor.phase_list = e.monitor.phase.tolist()
        e.monitor.reached = {int(p) for p in np.flatnonzero(self._reached[i])}
        e._acc = {k: float(v[i]) for k, v in self._acc.items()}
        e._push = float(self._push[i])
        u = self._push_undet[i]
        e._push_undetected = None if np.isnan(u) else float(u)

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
        self._obs = np.zeros(self.observation_space.shape, np.float32)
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
        np.clip(a, -1.0, 1.0, out=a)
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
        truncated = active & (self._k >= self.max_episode_steps)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _step_rows(self, rows, a, rewards, terminated, infos):
        e = self.envs[0]
        N, n, K = e.N, e.n, e.k_max
        P = e.packed
        phi_p, m_p = e.action_to_reference(a)
        if e._all_part:
            phi_s, m_s = phi_p, m_p
        else:
            kk = np.minimum(self._k[rows], K - 1)
            phi_s = e.plan.phi[kk]
            m_s = e.plan.torque[kk]
            phi_s[:, e.part_joints] = phi_p
            m_s[:, e.part_joints] = m_p
        if e._noisy:
            for i in rows:
                g = self.envs[i].np_random
                self._noise_phi[i] = g.normal(0.0, e.noise[0], N)
                self._noise_p[i] = g.normal(0.0, e.noise[1], N)
        X, CS, ws = self._X, self._CS, self._ws
        x_before = X[rows]
        cs_before = CS[rows]
        closed_loop_batch(rows, X, CS, P.joint, e._J_det, P.finger, P.scalar, self._O,
                          P.finger_of, P.first, np.ascontiguousarray(phi_s),
                          np.ascontiguousarray(m_s), e.detection == "ideal", self._noise_phi,
                          self._noise_p, ws["uv"], ws["cw"], ws["sc"], ws["aux"], ws["stages"],
                          ws["out"])
        out = ws["out"][rows]
        fail = out[:, OUT_OK] < 0.5  # state and outputs finite, checked in the kernel
        if fail.any():
            X[rows[fail]] = x_before[fail]
            CS[rows[fail]] = cs_before[fail]
            terminated[rows[fail]] = True
        ok = ~fail
        self._prev_action[rows] = a.astype(np.float32)
        cf = e._sl_cf
        if e.detection_delay:
            q = self._queue[rows]
            delayed = q[:, 0].copy()
            q[:, :-1] = q[:, 1:]
            q[:, -1] = CS[rows, cf]
            self._queue[rows] = q
            CS[rows, cf] = delayed
        contact = CS[rows, cf] > 0.5
        part_contact = contact[:, e.part_fingers]
        phase = self._monitor_step(rows, part_contact)
        self._k[rows] += 1
        obj = X[rows][:, e._i_obj]
        dd = obj - self._obj_prev[rows]
        move_cm = np.sqrt(dd[:, 0] * dd[:, 0] + dd[:, 1] * dd[:, 1]) / CM
        self._obj_prev[rows] = obj
        okr = rows[ok]
        self._up[okr] = out[ok, OUT_UP]
        self._uv[okr] = ws["uv"][okr]
        self._touch[okr] = out[ok, NOUT_SCALARS + N:NOUT_SCALARS + N + n]
        approach = ok & ~self._all_touched[rows]
        ar = rows[approach]
        self._push[ar] += X[ar, e._i_push] - x_before[approach, e._i_push]
        self._all_touched[ar] = (self._touch[ar][:, e.part_fingers] > 0.5).all(axis=1)
        first = ok & np.isnan(self._push_undet[rows]) & part_contact.any(axis=1)
        self._push_undet[rows[first]] = self._push[rows[first]]
        zero = np.zeros(len(rows))
        q_phi = np.where(ok, out[:, OUT_QE_PHI], zero)
        q_m = np.where(ok, out[:, OUT_QE_M], zero)
        nv = np.where(ok, out[:, OUT_NVALVE], zero)
        dch = np.where(ok, out[:, OUT_DIRCHG], zero)
        dev = q_phi + q_m
        acc = self._acc
        acc["q_e"][rows] += dev
        acc["q_e_phi"][rows] += q_phi
        acc["q_e_m"][rows] += q_m
        acc["n_uv"][rows] += nv
        acc["n_up"][rows] += dch
        w = e.weights
        in_grasp = (phase == GRASP).all(axis=1)
        grasp = np.where(in_grasp & ~self._grasped[rows], w["grasp"], 0.0)
        self._grasped[rows[in_grasp]] = True
        hold = zero.copy()
        if in_grasp.any():
            gr = rows[in_grasp]
            c = closeness_to_grasp(CS[gr][:, e._sl_mhat][:, e.part_joints], e._mgrasp_parr)
            s = 0.0
            for j in range(c.shape[1]):
                s = s + c[:, j]  # the single env's sum over joints, in the same order
            hold[in_grasp] = w["hold"] * s / c.shape[1]
        rel = self._grasped[rows] & ~self._released[rows] & (phase == REMOVAL).all(axis=1)
        release = np.where(rel, w["release"], 0.0)
        self._released[rows[rel]] = True
        terms = {"deviation": -w["deviation"] * dev, "valve": -w["valve"] * nv,
                 "pump": -w["pump"] * dch, "movement": -w["movement"] * move_cm,
                 "grasp": grasp, "hold": hold, "release": release}
        reward = terms["deviation"]
        for t in TERMS[1:]:
            reward = reward + terms[t]
        acc["return"][rows] += reward
        rewards[rows] = reward
        self._observe(rows)
        # infos: the keys FluidGripEnv.step returns, as SyncVectorEnv would batch them
        infos = self._put(infos, "object_position", rows, obj, (2,), np.float64)
        infos = self._put(infos, "true_contact", rows, self._touch[rows] > 0.5, (n,), bool)
        infos = self._put(infos, "contact", rows, contact, (n,), bool)
        infos = self._put(infos, "phase", rows, phase, (phase.shape[1],), np.int64)
        infos = self._put(infos, "u_p", rows, self._up[rows], (), np.float64)
        infos = self._put(infos, "u_v", rows, self._uv[rows], (N,), np.float64)
        rt = infos.get("reward_terms", {})
        for t in TERMS:
            rt = self._put(rt, t, rows, terms[t], (), np.float64)
        infos["reward_terms"] = rt
        infos["_reward_terms"] = self._mask(infos, "_reward_terms", rows)
        done_rows = rows[(self._k[rows] >= K) | fail]
        for i in done_rows:
            extra = {"failure": FAILURE} if terminated[i] else {}
            self._store_row(i)
            infos = self._add_info(infos, {**extra, **self.envs[i].episode_metrics()}, i)
        return infos

    def _monitor_step(self, rows, c):
        """GraspPetriNet.step over the rows (the same compiled rule, `petri.fire`)."""
        fire_rows(self._phase, rows, np.ascontiguousarray(c), self._reached)
        return self._phase[rows]

    def _observe(self, rows) -> None:
        """FluidGripEnv._obs over the rows, into self._obs (the same compiled encoding)."""
        e = self.envs[0]
        encode_rows(rows, self._CS, e._obs_src, e._obs_scale, self._phase, e._i_phase,
                    e._obs_plan, self._k, e.k_max, self._prev_action, self._up, e._ix,
                    e._obs_lo, e._obs_hi, self._obs)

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
