"""What an env is made of, composed into its one compiled step: dm_control's `Environment`
over its `Physics` and `Task`.

`EnvCore` holds the plan made for the planned object, the simulation (`simulation.physics.
GraspSimulation`: plant, controller, detection, their state), the task (`task.GraspTask`:
reward terms, weights, the episode's record), the observation (`observation.ObservationLayout`)
and the Petri-net monitor of the grasp phases; it binds their arrays into the bundles of
`episode.step_sample` (`StepState`, `StepTables`) and picks the compiled kernels for them
(`compiled.aot`). `FluidGripEnv` holds one, `FluidGripVectorEnv` one for its batch's
configuration and tables. It draws no random numbers: objects and sensor noise come from the
caller's generator (the env's `np_random`).
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env import task as T
from fluidgrip_env.compiled import aot
from fluidgrip_env.control.controller import control
from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.coordination.petri import GraspPetriNet, start_net
from fluidgrip_env.envs import encoding as enc
from fluidgrip_env.envs import episode as E
from fluidgrip_env.envs.config import EnvConfig
from fluidgrip_env.envs.encoding import ObsTables
from fluidgrip_env.envs.observation import ObservationLayout
from fluidgrip_env.layout import STATE
from fluidgrip_env.params import ObjectParams
from fluidgrip_env.plan import make_plan
from fluidgrip_env.plant.bundles import Held, Plant, Scratch
from fluidgrip_env.simulation.physics import GraspSimulation, check_arrays
from fluidgrip_env.simulation.sample import (
    FAILURES,
    Detector,
    Noise,
    Reference,
    measure_step,
    remember_valves,
)
from fluidgrip_env.task import GraspTask

# the dtypes whose arrays `step` copies into its action buffer without `action_copy`
F32, F64 = np.dtype(np.float32), np.dtype(np.float64)


def bad_action(name: str = "action") -> str:
    """The message for an action (or a batch, `name`) with a NaN or inf."""
    return (f"{name} must be finite (no NaN or inf); accepted range [-1, 1], finite values "
            "outside it are clipped")


BAD_ACTION = bad_action()


class EnvCore:
    """The env of `config` (an `EnvConfig`, or the env's keyword arguments to make one) without
    Gymnasium: the gripper with the plan for the planned object, the fingers participating
    under the agent's references, the task's reward weights and the plan samples the
    observation looks ahead; the simulation (`GraspSimulation`) takes the same config."""

    # the entries of a snapshot (get_state): the simulation's, then the agent's side
    STATE_KEYS = (*GraspSimulation.STATE_KEYS, "monitor", "episode", "prev_action", "phi_s",
                  "m_s", "history", "config")

    def __init__(self, config: EnvConfig | None = None, /, **options):
        if config is None:
            config = EnvConfig(**options)
        elif options:
            raise TypeError(f"EnvCore takes a config or options, not both: {sorted(options)}")
        elif not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        self.config = config
        self.params = params = config.params
        self.lookahead = config.lookahead
        self.weights = dict(config.reward_weights)
        self.planned_object = config.planned_object
        self.plan = make_plan(params, self.planned_object)
        self.k_max = self.plan.k_max
        self.sim = sim = GraspSimulation(config, self.plan.grasp_torque)
        self.N, self.n = N, n = sim.N, sim.n
        names = [f.name for f in params.fingers]
        participating = config.participating
        self.participating = participating
        self.part_fingers = np.array([names.index(f) for f in participating], np.int64)
        self.part_joints = np.array([q for q in range(N)
                                     if names[sim.packed.finger_of[q]] in participating],
                                    np.int64)
        self.Np = len(self.part_joints)
        self.n_action = 2 * self.Np

        self.m_grasp = self.plan.grasp_torque.copy()
        self.m_range = 2.0 * self.m_grasp
        self.obs_layout = layout = ObservationLayout(
            N, n, self.n_action, self.part_fingers, self.plan.phi, self.plan.torque,
            self.m_grasp, self.lookahead)
        self.monitor = GraspPetriNet(len(self.part_fingers), choose=aot.pick)
        self.task = GraspTask(self.weights, params.metrics, self.plan.torque, self.m_grasp,
                              sim.packed.finger_of, self.part_fingers, params.sim.sample_time)
        o = STATE.offsets(N)
        lay = np.zeros(T.NLAY, np.int64)
        lay[T.LAY_OX], lay[T.LAY_OY], lay[T.LAY_PUSH] = o["ox"], o["oy"], o["push"]
        oc = CONTROL.offsets(N, n)
        lay[T.LAY_CF], lay[T.LAY_MHAT] = oc["contact"], oc["mhat"]
        q = self.part_joints
        self._stroke_p, self._mrange_p = sim.stroke[q], self.m_range[q]
        self._iota_p = np.arange(self.Np, dtype=np.int64)
        # the fixed tables of `episode.step_sample`; the plan's arrays are read-only, these
        # copies writeable like every other argument, as they are after unpickling (aot.pick
        # takes the compiled step only for the types it was built for)
        P = sim.packed
        self.tables = E.StepTables(
            J=P.joint, Jd=sim.J_det, F=P.finger, S=P.scalar, finger_of=P.finger_of,
            first=P.first, ideal=sim.detection == "ideal", stroke_p=self._stroke_p,
            mrange_p=self._mrange_p, part_joints=q,
            plan_phi=np.array(self.plan.phi, order="C"),
            plan_m=np.array(self.plan.torque, order="C"), part_fingers=self.part_fingers,
            mgrasp_p=np.ascontiguousarray(self.m_grasp[q]), w=self.task.table, lay=lay,
            src=layout.src, scale=layout.scale, i_phase=layout.i_phase, obs_plan=layout.plan,
            ix=layout.ix, lo=layout.lo, hi=layout.hi)
        self._obs_tables = ObsTables(layout.src, layout.scale, layout.i_phase, layout.plan,
                                     layout.ix, layout.lo, layout.hi)
        # what an episode starts from: the plan's first references as the previous action
        self.start_action = self.reference_to_action(self.plan.phi[0][q],
                                                     self.plan.torque[0][q])
        # the agent's side of the compiled step's state (the simulation holds the physics'):
        # the episode's record and history, the contact flags, the references in effect
        self._ep = np.zeros(T.episode_size(N, n))
        self._hist = np.zeros((self.k_max, E.history_width(N, n, len(self.part_fingers))))
        self._flags = np.zeros((2, n), bool)  # detected and true contact per finger (finish)
        self._phi_s, self._m_s = np.zeros(N), np.zeros(N)
        self._prev_action = np.zeros(self.n_action, np.float32)
        # the action as the compiled step reads it (float64), and the shape `step` accepts
        self._action = np.zeros(self.n_action)
        self._action_shape = (self.n_action,)
        self._obs_out = np.zeros(layout.lo.shape, np.float32)
        self._hist_cols = self._history_columns()
        self._bind()

    @property
    def object(self):
        """The object of the current episode (ObjectParams; None before the first start)."""
        return self.sim.object

    @property
    def failure(self):
        """What the last sample's state passed where it failed (the step rolled it back)."""
        return self.sim.failure

    # ----------------------------------------------------------------- episodes
    def start_state(self, obj: ObjectParams, st: E.StepState) -> None:
        """Fill the state arrays `st` (this core's, or a row of a batch) in place for an
        episode with `obj`, its observation included."""
        O, x, cs = self.sim.initial(obj)
        # in place: the compiled step's bundles hold these arrays, so they are bound (each
        # array's type checked against the compiled module's) once, not at every start
        st.O[:], st.x[:], st.cs[:] = O, x, cs
        st.phi_s[:] = self.plan.phi[0]
        st.m_s[:] = self.plan.torque[0]
        st.noise_phi[:] = 0.0
        st.noise_p[:] = 0.0
        st.queue[:] = 0.0
        st.flags[:] = False
        start_net(st.phase, st.reached, st.k_sp)
        st.prev[:] = self.start_action
        st.ep[:] = 0.0
        st.ep[T.E_OBJ_X], st.ep[T.E_OBJ_Y] = obj.position
        st.hist[:] = 0.0
        t = self.tables
        self._judge_fn(st, t)  # the criteria at the start (phase 1 reached)
        # a row of a batch has the types of this core's own arrays: the same kernel
        self._observe_fn(st.ep, st.cs, st.phase, st.prev, self._obs_tables, st.obs)

    def start(self, obj: ObjectParams) -> None:
        """Start an episode with `obj` (checked clear by the caller)."""
        self.start_state(obj, self._state)
        self.sim.start(obj)

    # ----------------------------------------------------------------- actions
    def reference_to_action(self, phi_s, m_s) -> np.ndarray:
        """Physical references of the participating joints -> action in [-1, 1] (float32)."""
        phi_s = np.asarray(phi_s, dtype=float)
        m_s = np.asarray(m_s, dtype=float)
        a = np.concatenate([2.0 * phi_s / self._stroke_p - 1.0, m_s / self._mrange_p])
        return a.astype(np.float32)

    def action_to_reference(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Action (or a batch of actions along the last axis) -> (phi_s, M_s) of the
        participating joints."""
        a = np.asarray(action, dtype=float)
        if a.ndim == 0 or a.shape[-1] != self.n_action:
            raise ValueError(f"action must have {self.n_action} entries along its last axis, "
                             f"got shape {a.shape}")
        A = np.ascontiguousarray(a.reshape(-1, self.n_action))
        phi = np.empty((A.shape[0], self.Np))
        m = np.empty((A.shape[0], self.Np))
        enc.map_action_rows(A, self._stroke_p, self._mrange_p, self._iota_p, phi, m)
        shape = a.shape[:-1] + (self.Np,)
        return phi.reshape(shape), m.reshape(shape)

    def action_copy(self, action, shape=None, name="action") -> np.ndarray:
        """The action (of `shape`: one action by default) as a float64 copy, not yet clipped;
        a one-line ValueError for a wrong shape or dtype."""
        shape = self._action_shape if shape is None else shape
        a = np.asarray(action)
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{name} must be real numbers, got dtype {a.dtype}")
        return a.astype(np.float64)

    def _check_action(self, action) -> np.ndarray:
        """The action as a float64 copy clipped to [-1, 1]; ValueError where it is not finite
        (the compiled step makes the same check itself, without this call)."""
        a = self.action_copy(action)
        if not self._clip_fn(a):
            raise ValueError(BAD_ACTION)
        return a

    # ----------------------------------------------------------------- step
    def step(self, action, rng) -> bool:
        """One sample with `action` (noise drawn from `rng` where the sensors are noisy);
        True where the plant left its bounds (then `failure` names the bound and the sample
        is rolled back). ValueError for an action that is not finite or has the wrong shape,
        before anything changes."""
        sim = self.sim
        if sim.object is None:
            raise RuntimeError("call start(obj) (or set_state) before step()")
        if sim.integrator == "rk4":
            a = self._action
            if (type(action) is np.ndarray and action.shape == self._action_shape
                    and (action.dtype is F32 or action.dtype is F64)):
                # the common case (a policy's or the plan's array): no new array, and with
                # `...` rather than `:` no slice object either
                a[...] = action
            else:
                a[:] = self.action_copy(action)
            # the noise is drawn only for a valid action: the step checks it before anything
            # else, so a rejected action leaves the simulation and the RNG as they were
            if sim.noisy:
                if not np.isfinite(a).all():
                    raise ValueError(BAD_ACTION)
                sim.draw_noise(rng, sim.noise_phi, sim.noise_p)
            status = self._step_fn(*self._call_args)
            failed = False
            if status:  # not E.STEP_OK, which is 0
                if status == E.STEP_BAD_ACTION:
                    raise ValueError(BAD_ACTION)
                failed = True
        else:
            a = self._check_action(action)
            if sim.noisy:
                sim.draw_noise(rng, sim.noise_phi, sim.noise_p)
            failed = self._step_radau(a)
        if failed:
            sim.fail(float(self._ep[T.E_OK]))
        return failed

    def _step_radau(self, a) -> bool:
        """step_sample with scipy's Radau for the plant (the fidelity reference): `a` is
        checked and clipped already."""
        from fluidgrip_env.plant.reference import integrate_sample_radau

        st, t = self._state, self.tables
        E.begin_sample(a, st, t)
        up = control(st.cs, t.J, t.S, t.finger_of, st.phi_s, st.m_s, st.uv_new, st.cw)
        uv_prev = CONTROL.views(st.cs, self.N, self.n)["valve"].copy()
        plant = Plant(t.J, t.F, t.S, st.O, t.first)
        integrate_sample_radau(st.x, plant, Held(up, uv_prev, st.uv_new), st.sc, st.aux)
        remember_valves(st.cs, st.uv_new)
        measure_step(st.x, st.cs, plant, Detector(t.Jd, t.finger_of, t.ideal),
                     Reference(st.phi_s, st.m_s), Noise(st.noise_phi, st.noise_p), up,
                     st.uv_new, st.cw, Scratch(st.sc, st.aux, st.stages), st.out)
        return E.end_sample(a, st, t)

    # ----------------------------------------------------------------- reading
    @property
    def k(self) -> int:
        """Samples taken in this episode."""
        return int(self._ep[T.E_K])

    @property
    def state(self) -> E.StepState:
        """The arrays the compiled step reads and writes (`episode.StepState`); they change
        in place."""
        return self._state

    @property
    def observation(self) -> np.ndarray:
        """The observation the last step (or start) wrote; it changes in place."""
        return self._obs_out

    def criteria(self) -> dict:
        """The paper's criteria for the episode so far, and success (`task.criteria`:
        what the compiled step's `task.judge` wrote)."""
        return T.criteria(self._ep.tolist())

    def readings(self) -> dict:
        """What a frame shows now, by name (copies): the simulation's readings
        (`GraspSimulation.readings`), each finger's phase (0 for a finger that does not
        participate) and the last pump command."""
        phases = np.zeros(self.n, np.int64)
        phases[self.part_fingers] = self.monitor.phase
        return {**self.sim.readings(), "phases": phases,
                "pump_command": float(self._ep[T.E_UP])}

    def _history_columns(self) -> dict:
        """name -> (columns of the history table, dtype), in `episode.HISTORY` order."""
        w = {"N": self.N, "n": self.n, "np": len(self.part_fingers)}
        cols, c = {}, 0
        for name, size in E.HISTORY:
            width = w.get(size, size)
            dtype = bool if "contact" in name else (np.int64 if name == "phase" else np.float64)
            cols[name] = (c if size == 1 else slice(c, c + width), dtype)
            c += width
        return cols

    def history(self) -> dict:
        """Recorded signals of the current episode as arrays (for plots and metrics)."""
        kk = min(self.k, self.k_max)
        return {name: self._hist[:kk, col].astype(dtype)
                for name, (col, dtype) in self._hist_cols.items()}

    def encode(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The observation clipped to [lo, hi] (float32 arrays; +-inf: unclipped, which
        `diagnostics.measure` reads to see what clipping hides; the bounds' types decide
        whether the compiled observe fits, so it is picked here)."""
        out = np.empty(self._obs_out.shape, np.float32)
        args = self._observe_args(lo, hi, out)
        aot.pick("observe", E.observe, args)(*args)
        return out

    # ----------------------------------------------------------------- kernels
    def _bind(self) -> None:
        """The arrays of `episode.step_sample` (its StepState: the simulation's and this
        core's) and the kernels picked for them. Rebuilt whenever an array is replaced
        (construction, unpickling)."""
        sim, ws, m = self.sim, self.sim.ws, self.monitor
        self._state = E.StepState(
            x=sim.x, cs=sim.cs, O=sim.O, noise_phi=sim.noise_phi,
            noise_p=sim.noise_p, uv_new=ws.uv_new, cw=ws.cw, sc=ws.sc, aux=ws.aux,
            stages=ws.stages, out=ws.out, x_before=sim.x_before, cs_before=sim.cs_before,
            phi_s=self._phi_s, m_s=self._m_s, ep=self._ep, phase=m.phase,
            reached=m.reached_mask, k_sp=m.k_sp, contact=m.contact, flags=self._flags,
            queue=sim.queue, hist=self._hist, prev=self._prev_action, obs=self._obs_out)
        self._call_args = (self._action, self._state, self.tables)
        # the ahead-of-time entry points where they were built for these arrays (compiled.aot)
        calls = self.kernel_calls()
        self._step_fn = aot.pick("step_sample", E.step_sample, calls["step_sample"])
        self._clip_fn = aot.pick("clip_action", enc.clip_action, calls["clip_action"])
        self._observe_fn = aot.pick("observe", E.observe, calls["observe"])
        self._judge_fn = aot.pick("judge", T.judge, calls["judge"])

    def kernel_calls(self) -> dict:
        """name -> arguments of each jitted function called from Python (`aot.EXPORTS`);
        the action buffer stands for what `step` makes of any action (a float64 array of its
        shape); `compiled.build` compiles the exports for these types."""
        t = self.tables
        return {"step_sample": self._call_args,
                "observe": self._observe_args(t.lo, t.hi, self._obs_out),
                "clip_action": (self._action,), "judge": (self._state, t)}

    def _observe_args(self, lo, hi, out) -> tuple:
        t = self.tables
        tab = ObsTables(t.src, t.scale, t.i_phase, t.obs_plan, t.ix, lo, hi)
        return (self._ep, self.sim.cs, self.monitor.phase, self._prev_action, tab, out)

    # ----------------------------------------------------------------- state
    def get_state(self) -> dict:
        """A plain, deep-copied snapshot: the simulation's part, the monitor, the episode."""
        return {
            **self.sim.get_state(), "monitor": self.monitor.state(),
            "episode": self._ep.copy(), "prev_action": self._prev_action.copy(),
            "phi_s": self._phi_s.copy(), "m_s": self._m_s.copy(), "history": self._hist.copy(),
            "config": self.snapshot_config(),
        }

    def set_state(self, s: dict, checked: bool = False) -> None:
        """Restore a snapshot of `get_state()`; unless the caller has `checked` it,
        `check_state` first, so that a bad snapshot changes nothing. The restore happens whole
        or not at all: should any part of it fail, the state before it is put back."""
        if not checked:
            self.check_state(s)
        before = self.get_state() if self.object is not None else None
        try:
            self._restore(s)
        except Exception:
            if before is None:
                self.sim.object = None  # as it was: never started
            else:
                self._restore(before)
            raise

    def _restore(self, s: dict) -> None:
        self.sim.restore(s)
        self.monitor.set_state(s["monitor"])
        self._ep[:] = s["episode"]
        self._prev_action[:] = s["prev_action"]
        self._phi_s[:], self._m_s[:] = s["phi_s"], s["m_s"]
        self._hist[:] = s["history"]
        self._observe_fn(*self.kernel_calls()["observe"])  # the restored state's observation

    def check_state(self, s: dict, extra=()) -> None:
        """ValueError/TypeError naming the first bad entry of a snapshot (with the keys
        `extra` beside `STATE_KEYS`, which the caller checks); changes nothing."""
        if not isinstance(s, dict):
            raise TypeError(f"state must be a dict from get_state(), got {type(s).__name__}")
        keys = {*self.STATE_KEYS, *extra}
        if set(s) != keys:
            raise ValueError(f"state needs exactly the keys {sorted(keys)}; missing "
                             f"{sorted(keys - set(s))}, unknown {sorted(set(s) - keys)}")
        check_arrays(s, {"episode": self._ep, "prev_action": self._prev_action,
                         "phi_s": self._phi_s, "m_s": self._m_s, "history": self._hist})
        self.sim.check_state(s)
        for name, lo, hi in (("prev_action", -1.0, 1.0), ("phi_s", 0.0, self.sim.stroke),
                             ("m_s", -self.m_range, self.m_range)):
            lo, hi = np.broadcast_to(lo, s[name].shape), np.broadcast_to(hi, s[name].shape)
            bad = np.flatnonzero((s[name] < lo) | (s[name] > hi))
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"state[{name!r}][{i}] must be in [{lo[i]:g}, {hi[i]:g}], "
                                 f"got {s[name][i]!r}")
        self.monitor.check_state(s["monitor"], self.k_max)
        k = s["episode"][T.E_K]
        if not (k == int(k) and 0 <= k <= self.k_max):
            raise ValueError(f"state['episode'] holds the sample count {k}, accepted "
                             f"0..{self.k_max}")
        if not isinstance(s["config"], dict):
            raise TypeError("state['config'] must be the dict that get_state() returns")
        if s["config"] != self.snapshot_config():
            mine = self.snapshot_config()
            diff = sorted(key for key, v in mine.items() if s["config"].get(key) != v)
            raise ValueError(f"state['config']: the snapshot is of an env with another "
                             f"{', '.join(diff) or 'configuration'} than this one's")
        self._check_consistent(s, int(k))

    def _check_consistent(self, s: dict, k: int) -> None:
        """ValueError naming the first entry of a snapshot that no episode of `k` samples
        leaves: what every step keeps (tests/test_hardening.py checks it along episodes)."""
        ep, mon = s["episode"], s["monitor"]
        if np.any(s["history"][min(k, self.k_max):] != 0.0):
            raise ValueError(f"state['history'] holds rows past the episode's {k} samples")
        reached = set(int(p) for p in mon["reached"])
        if 1 not in reached or not set(mon["phase"].tolist()) <= reached:
            raise ValueError(f"state['monitor']: a finger in a phase it never reached (phases "
                             f"{mon['phase'].tolist()}, reached {sorted(reached)})")
        if int(ep[T.E_PHASES]) != sum(1 << p for p in reached):
            raise ValueError("state['episode']: its reached phases are not the monitor's")
        k3, k5 = mon["k_sp3"], mon["k_sp5"]
        if (k3 is None) == (3 in reached) or (k5 is None) == (5 in reached):
            raise ValueError("state['monitor']: k_sp3 and k_sp5 are set exactly when phases 3 "
                             "and 5 were reached")
        if (k3 is not None and k3 > k) or (k5 is not None and not k3 <= k5 <= k):
            raise ValueError(f"state['monitor']: key samples k_sp3 {k3}, k_sp5 {k5} must lie "
                             f"in order within the episode's {k} samples")
        flags = (T.E_DETECTED, T.E_ALL_TOUCHED, T.E_GRASPED, T.E_RELEASE_REACHED, T.E_SUCCESS,
                 T.E_COMPLETE, T.E_RELEASED)
        counts = ((T.E_IN3, k), (T.E_HELD, ep[T.E_IN3]), (T.E_NUV, k * self.N))
        t_a = self.params.sim.sample_time
        moved = k * t_a * self.params.sim.object_speed_bound
        for i, ok in (*((i, ep[i] in (0.0, 1.0)) for i in flags),
                      *((i, ep[i] == int(ep[i]) and 0 <= ep[i] <= hi) for i, hi in counts),
                      (T.E_NUP, 2 * ep[T.E_NUP] == int(2 * ep[T.E_NUP]) and 0 <= ep[T.E_NUP] <= k),
                      # 0 before the first sample, else 1 or the failure's code
                      (T.E_OK, ep[T.E_OK] in ((0.0,) if k == 0 else (1.0, *FAILURES))),
                      *((i, ep[i] >= 0.0) for i in (T.E_QE, T.E_QE_PHI, T.E_QE_M, T.E_PUSH_UNDET)),
                      (T.E_MOVED, 0.0 <= ep[T.E_MOVED] <= moved),
                      (T.E_PUSH, ep[T.E_PUSH] >= ep[T.E_PUSH_UNDET]),
                      (T.E_UP, abs(ep[T.E_UP]) <= 1.0),
                      (T.E_QE, abs(ep[T.E_QE] - ep[T.E_QE_PHI] - ep[T.E_QE_M])
                       <= 1e-9 * ep[T.E_QE])):
            if not ok:
                raise ValueError(f"state['episode'][{i}] = {float(ep[i])!r}: no episode of "
                                 f"{k} samples leaves it")
        obj = STATE.views(s["x"], self.N)
        for i, value, start in ((T.E_OBJ_X, obj["ox"][0], s["obj0"][0]),
                                (T.E_OBJ_Y, obj["oy"][0], s["obj0"][1])):
            # the displacement is the position less the start, rounded once (1e-12 m)
            if k and (ep[i] != value or abs(ep[i + T.E_DX - T.E_OBJ_X] - (value - start)) > 1e-12):
                raise ValueError(f"state['episode'][{i}]: the object's position or displacement "
                                 "is not the plant's")
        self._check_reward(ep, k)

    def _check_reward(self, ep: np.ndarray, k: int) -> None:
        """The last reward is the sum of its terms, each within what one sample can earn, and
        the return within what the record's sums allow (rounding: 1e-9 of its scale)."""
        w = [self.weights[t] for t in T.TERMS]
        terms = ep[T.E_TERMS:T.E_TERMS + len(T.TERMS)]
        move = self.params.sim.sample_time * self.params.sim.object_speed_bound / T.CM
        limits = ((-w[0] * ep[T.E_QE], 0.0), (-w[1] * self.N, 0.0), (-w[2], 0.0),
                  (-w[3] * move, 0.0), (0.0, w[4]), (0.0, w[5]), (0.0, w[6]))
        total = 0.0
        for j, (term, (lo, hi)) in enumerate(zip(terms, limits, strict=True)):
            if not lo - 1e-9 * abs(lo) <= term <= hi:
                raise ValueError(f"state['episode']: its {T.TERMS[j]} reward term {float(term)!r} "
                                 f"lies outside [{lo:g}, {hi:g}]")
            total += term
        if ep[T.E_REWARD] != total:
            raise ValueError("state['episode']: its reward is not the sum of its terms")
        lo = -(w[0] * ep[T.E_QE] + w[1] * ep[T.E_NUV] + w[2] * ep[T.E_NUP] + w[3] * k * move)
        hi = (w[4] * ep[T.E_GRASPED] + w[5] * min(ep[T.E_IN3], self.task.table[T.W_HOLD_N])
              + w[6] * ep[T.E_RELEASE_REACHED])
        slack = 1e-9 * (1.0 + abs(lo) + abs(hi))
        if not lo - slack <= ep[T.E_RETURN] <= hi + slack:
            raise ValueError(f"state['episode']: its return {float(ep[T.E_RETURN])!r} lies "
                             f"outside [{lo:.6g}, {hi:.6g}], what its {k} samples can earn")

    def snapshot_config(self) -> dict:
        """What a snapshot shares with the env it is restored into, beside the parameters:
        the plan's object, the fingers, the observation, the reward and the sensing."""
        sim = self.sim
        return {"planned_object": self.planned_object, "participating": self.participating,
                "lookahead": self.lookahead, "reward_weights": dict(self.weights),
                "detection": sim.detection, "integrator": sim.integrator,
                "sensor_noise": tuple(sim.noise), "detection_delay": sim.detection_delay,
                "detector_model_error": sim.detector_model_error}

    def __getstate__(self):
        d = self.__dict__.copy()
        # references into the other arrays, and the functions picked for them: rebuilt on
        # unpickling
        d["_state"] = d["_call_args"] = None
        d["_step_fn"] = d["_clip_fn"] = d["_observe_fn"] = d["_judge_fn"] = None
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._bind()
