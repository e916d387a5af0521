"""FluidGrip-v3: coordinate the fingers of a compliant fluidic gripper grasping a cylinder."""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fluidgrip_env.closed_loop import (
    FAILURES,
    Workspace,
    measure_step,
    new_control_state,
    substep_factor,
)
from fluidgrip_env.compiled import aot
from fluidgrip_env.control.controller import control
from fluidgrip_env.control.layout import (
    C_MHAT,
    C_VALVE,
    control_state_size,
    finger_contacts_at,
)
from fluidgrip_env.coordination.petri import GraspPetriNet
from fluidgrip_env.envs import encoding as enc
from fluidgrip_env.envs import episode as E
from fluidgrip_env.envs.episode import E_K, E_REWARD, E_TERMS, E_UP
from fluidgrip_env.envs.observation import ObservationLayout
from fluidgrip_env.envs.task import GraspTask, reward_weights_of
from fluidgrip_env.params import (
    GripperParams,
    ObjectParams,
    check_integer,
    check_range,
)
from fluidgrip_env.plan import make_plan
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.kinematics import finger_clearance
from fluidgrip_env.plant.packing import object_array, pack
from fluidgrip_env.plant.state import initial_state
from fluidgrip_env.scenarios import PLANNED_OBJECT, random_object, resolve
from fluidgrip_env.scenarios import random_ranges as random_ranges_of

DEFAULT_NOISE = (0.1 * math.pi / 180.0, 200.0)  # sigma of angle (rad) and pressure (Pa) sensors
MAX_STEPS = 20_000      # RK4 steps a sample (the worst accepted object needs ~3200)
# the dtypes whose arrays `step` copies into its action buffer without _action_copy
F32, F64 = np.dtype(np.float32), np.dtype(np.float64)
BAD_ACTION = ("action must be finite (no NaN or inf); accepted range [-1, 1], finite values "
              "outside it are clipped")


class ObjectOverlapError(ValueError):
    """The object touches or overlaps an open finger at the start: no grasping task."""


def _display_reason() -> str | None:
    """Why render_mode="human" cannot open a window here, or None where it can."""
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return ("render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY "
                "is set; use render_mode='rgb_array' (frames as arrays, e.g. for "
                "gymnasium.wrappers.RecordVideo)")
    import matplotlib

    backend = matplotlib.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or "inline" in backend:
        return (f"render_mode='human' needs an interactive matplotlib backend; this one is "
                f"{backend!r} (set MPLBACKEND, e.g. TkAgg), or use render_mode='rgb_array'")
    return None


class FluidGripEnv(gym.Env):
    r"""
    ## Description
    A planar two-finger (thumb, forefinger) elastic gripper driven by flexible fluidic actuators
    closes on a deformable cylinder lying on a table, as in Section III of "Low-level finger
    coordination ..." (the paper in `docs/`). One reversible pump feeds all actuator chambers
    through one on/off valve per joint. The env owns the low-level controller (per joint position
    or torque control, a nonlinear PI pump controller) and the model-based contact detection; the
    agent is the *coordination layer* above them: at every sample it chooses the modified reference
    w_s = (phi_s, M_s) of the participating joints. Passing the plan through unchanged (w_s = w_r)
    is the uncoordinated grasp; the paper's Petri net with Table I is one scripted policy
    (`fluidgrip_env.baselines.policies.PetriNetCoordination`). A step is one sample t_a = 50 ms;
    an episode is the plan's k_max = 70 samples (3.5 s).

    ## Action Space
    `Box(-1, 1, (2 N_p,), float32)` for the N_p joints of the participating fingers (default all
    4: thumb joint 1, thumb joint 2, forefinger joint 1, forefinger joint 2). Finite values outside
    [-1, 1] are clipped; NaN, inf or a wrong shape raise `ValueError`.

    | Index        | Meaning               | Affine map to physical units            | Unit |
    |--------------|-----------------------|-----------------------------------------|------|
    | 0..N_p-1     | reference angle phi_s | phi_s = (a + 1)/2 * stroke (0 .. 90 deg)| rad  |
    | N_p..2N_p-1  | reference torque M_s  | M_s = a * 2 M_grasp (0.050 / 0.019 N m) | N m  |

    `env.unwrapped.reference_to_action(phi_s, M_s)` and `action_to_reference(a)` convert both ways.

    ## Observation Space
    `Box(low, high, (4N + 2n + 2N(L+1) + 2N_p + 3,), float32)`, N joints, n fingers, L look-ahead
    samples (default N = 4, n = 2, L = 3: 63 entries). Only what the real gripper knows: never the
    object's pose or the true contacts.

    | Entries          | Meaning                                        | Unit / scale          |
    |------------------|------------------------------------------------|-----------------------|
    | N                | measured joint angles                          | rad                   |
    | N                | angular velocity estimate (backward difference)| rad/s                 |
    | N                | measured chamber pressures                     | 5 bar                 |
    | 1                | pump line pressure                             | 5 bar                 |
    | N                | torque estimate M_hat of the detection         | M_grasp of the joint  |
    | n                | detected contact per finger C                  | 0 / 1                 |
    | n                | grasp phase of the env's Petri-net monitor     | (phase - 1) / 4       |
    | N (L+1)          | planned angle phi_r at k .. k+L                | rad                   |
    | N (L+1)          | planned torque M_r at k .. k+L                 | M_grasp of the joint  |
    | 2 N_p            | previous action                                | as the action         |
    | 1                | pump command u_P of the last sample            | -1 .. 1               |
    | 1                | time k / k_max                                 | -                     |

    Bounds are physical (`envs/observation.py`); values are clipped to them as a safeguard,
    which the plant's limits keep from ever being active. `env.unwrapped.obs_slices` names the
    blocks ("angle", "contact", "time", ...).

    ## Rewards
    Per step, with weights from `reward_weights` (defaults in brackets):
    - `deviation` [-0.05 x]: the step's term of Q_e (eqs. 18-20), relative angle deviation
      (phi_s - phi)/max(|phi_s|, 5 deg) squared plus (K_R (M_s - M))^2, K_R = 1/(2 max M_grasp),
      against the commanded reference and the true joint torques;
    - `valve` [-0.01 x]: open valves this sample (eq. 21); `pump` [-0.05 x]: pump direction changes
      (eq. 22, 1/2 for a step to or from zero);
    - `movement` [-1.0 x]: object displacement this sample, cm;
    - `grasp` [+5]: once, when every participating finger reaches phase 3;
    - `hold` [+0.2 x]: per sample in phase 3, for at most the plan's hold (15 samples), the mean
      over joints of exp(-((M_hat - M_grasp)/M_grasp)^2);
    - `release` [+5]: once, when all reach phase 5 after phase 3 with a good grasp: the
      planned hold kept, the object moved at most `MetricParams.move_bound`, no
      participating finger touching it (`is_success` judged at the release).
    Each term (already weighted) is in `info["reward_terms"]`; the reward is their sum.

    ## Info
    Every step: `object_position` (m, true, array (2,)), `true_contact` and `contact` (detected)
    per finger, `phase` (the monitor's current phase per participating finger), `u_p`, `u_v`,
    `reward_terms`; `failure` on termination. At reset: `plan` (w_r for all samples, k_PC,
    k_PDE, k_max, participating joints) and `object`. Every step also carries the paper's
    criteria of the episode so far, as `episode_metrics()` returns them (so the last step of an
    episode cut by any TimeLimit has them): `phases` (reached), `is_success` (below),
    `phases_complete` (1, 3 and 5 reached), `held_samples`, `released`, `moved_cm`,
    `phase3_not_reached`, `n_up`, `n_uv`, `dx_cm`, `dy_cm`, `q_e` (with its
    `q_e_angle` and `q_e_torque` parts), `push_impulse_ns` (contact force on the object
    integrated while some but not all participating fingers touch it, until all touch),
    `push_undetected_ns` (its part up to the sample in which a contact is first detected, which
    no policy can act on), `return`.

    `is_success`, a good grasp, all of: phases 1, 3 and 5 reached; held: in at least the plan's
    hold (`env.unwrapped.hold_samples`, the samples at the full grasp torque: 15) samples with
    every participating finger in phase 3, each participating finger's true joint-torque sum
    within `MetricParams.hold_tolerance` (35 %) of its planned grasp torque sum; released: phase
    5 reached after the grasp and no participating finger touching the object at the end; the
    object moved by at most `MetricParams.move_bound` (1.5 cm).

    ## Starting State
    Fingers on their open stops, chambers at zero gauge pressure, the pump at rest, the object at
    rest where the scenario puts it (Table II, a custom object, or a random perturbation drawn
    from the env's `np_random`). The state is deterministic given the object.

    ## Episode End
    - Termination: the plant left its physical bounds: a chamber pressure, a joint or the
      object speed past `SimParams.pressure_bound`, `joint_speed_bound`, `object_speed_bound`
      (a diverged integration), a pad deeper in the object than `penetration_bound` times its
      radius (a crushed object, past the contact model), or a non-finite state.
      `info["failure"]` names the bound; the sample is rolled back, so the observation, the
      reward (0) and the metrics are those of the last state within the bounds.
    - Truncation: at the plan's end, k_max samples (70 by default), by the env itself, or
      earlier by a shorter TimeLimit (the registration's is 70).

    ## Arguments
    | Parameter        | Type                     | Default  | Description                         |
    |------------------|--------------------------|----------|-------------------------------------|
    | `scenario`       | int, str, ObjectParams, dict | "random" | "random" (`random_ranges`), |
    |                  |                          |          | 1-6 (Table II), an object           |
    | `render_mode`    | str or None              | None     | "rgb_array" or "human"              |
    | `params`         | GripperParams            | defaults | hand, hydraulics, controller, plan  |
    | `planned_object` | ObjectParams             | Table II planned | object the plan was made for|
    | `detection`      | "model" or "ideal"       | "model"  | model-based or true contacts        |
    | `participating`  | tuple of finger names    | all      | fingers whose references are actions|
    | `lookahead`      | int                      | 3        | plan samples ahead in the obs.      |
    | `sensor_noise`   | bool or (rad, Pa)        | False    | Gaussian noise; True: 0.1 deg, 200Pa|
    | `reward_weights` | dict                     | above    | weights of the reward terms         |
    | `integrator`     | "rk4" or "radau"         | "rk4"    | RK4, or scipy Radau (slow reference)|
    | `detection_delay`| int, samples             | 0        | contact flags reach controller and  |
    |                  |                          |          | policy this many samples late       |
    | `detector_model_error` | float              | 0.0      | relative error of the detector's    |
    |                  |                          |          | elastic-return model (tau0, k_E)    |
    | `random_ranges`  | dict of (lo, hi), SI     | below    | the random objects' distribution:   |
    |                  |                          |          | radius, x, y, mass, stiffness,      |
    |                  |                          |          | static_friction; uniform in each    |
    | `width`, `height`| int, pixels              | 480, 480 | rendered frame size (64-4096)       |

    The default scenario is "random", the task a policy is trained for: an object drawn at
    every reset from the env's `np_random`, uniformly within `scenarios.RANDOM_RANGES` (radius
    1-2.4 cm, x -0.5..0.5 cm, y 4-5.5 cm: around the planned object at (0, 4.75) cm; mass
    50-200 g, k_r 500-2000 N/m, mu_s 0.3-0.5) unless `random_ranges` overrides a range. The
    paper's scenarios are `scenario=1` ... `6`.

    ```python
    >>> import gymnasium as gym, fluidgrip_env
    >>> env = gym.make("FluidGrip-v3", scenario=5)
    >>> obs, info = env.reset(seed=0, options={"scenario": 3})
    >>> obs.shape, sorted(info["plan"])[:3]
    ((63,), ['k_max', 'k_pc', 'k_pde'])

    ```

    ## Version History
    - v3: the release bonus is paid only for a good grasp, so that the return ranks
      policies as `is_success` does; the dynamics are v2's.
    - v2: an object's contact takes more RK4 steps where it is stiff, damped or light; a state
      past a physical bound ends the episode as a failure; the default scenario is "random".
    - v1: position control in detected contact presses with at most M_grasp; one K_R in Q_e;
      `is_success` is a good grasp; the criteria in every step's info.
    - v0: initial version (v0-v2 are retired; CHANGELOG.md has every change).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, scenario="random", *, render_mode: str | None = None,
                 params: GripperParams | None = None,
                 planned_object: ObjectParams | None = None, detection: str = "model",
                 participating=None, lookahead: int = 3, sensor_noise=False,
                 reward_weights: dict | None = None, integrator: str = "rk4",
                 detection_delay: int = 0, detector_model_error: float = 0.0,
                 random_ranges: dict | None = None, width: int = 480, height: int = 480):
        if render_mode == "human" and (why := _display_reason()) is not None:
            raise ValueError(why)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.width = check_integer("width", width, 64, 4096)
        self.height = check_integer("height", height, 64, 4096)
        self.random_ranges = random_ranges_of(random_ranges)
        if params is None:
            params = GripperParams()
        if not isinstance(params, GripperParams):
            raise TypeError(f"params must be a GripperParams, got {type(params).__name__}")
        self.params = params
        if detection not in ("model", "ideal"):
            raise ValueError(f"detection must be 'model' or 'ideal', got {detection!r}")
        self.detection = detection
        if integrator not in ("rk4", "radau"):
            raise ValueError(f"integrator must be 'rk4' or 'radau', got {integrator!r}")
        self.integrator = integrator
        self.detection_delay = check_integer("detection_delay", detection_delay, 0, 10)
        self.detector_model_error = check_range("detector_model_error", detector_model_error,
                                                -0.5, 0.5)
        if planned_object is not None and not isinstance(planned_object, ObjectParams):
            raise TypeError(f"planned_object must be an ObjectParams, got "
                            f"{type(planned_object).__name__}")
        self.lookahead = check_integer("lookahead", lookahead, 0, 20)
        self.noise = self._check_noise(sensor_noise)
        self.weights = reward_weights_of(reward_weights)

        self.planned_object = planned_object or PLANNED_OBJECT
        self.plan = make_plan(params, self.planned_object)
        self.k_max = self.plan.k_max
        self.packed = pack(params, self.plan.grasp_torque)
        self._check_step_count()
        # the detector's actuator model: elastic return torque off by the model error
        self._J_det = self.packed.joint.copy()
        self._J_det[:, L.J_TAU0] *= 1.0 + self.detector_model_error
        self._J_det[:, L.J_KE] *= 1.0 + self.detector_model_error
        self.N = params.n_joints
        self.n = len(params.fingers)
        names = [f.name for f in params.fingers]
        if participating is None:
            participating = tuple(names)
        participating = tuple(participating)
        bad = [f for f in participating if f not in names]
        if bad or not participating or len(set(participating)) != len(participating):
            raise ValueError(f"participating must be distinct finger names from {names}, "
                             f"got {participating!r}")
        self.participating = participating
        self.part_fingers = np.array([names.index(f) for f in participating], np.int64)
        self.part_joints = np.array([q for q in range(self.N)
                                     if names[self.packed.finger_of[q]] in participating],
                                    np.int64)
        self.Np = len(self.part_joints)

        joints = params.joints()
        self.stroke = np.array([j.stroke for j in joints])
        self.m_grasp = self.plan.grasp_torque.copy()
        self.m_range = 2.0 * self.m_grasp
        self._scenario = self._resolve_scenario(scenario)
        if self._scenario == "random":
            # ranges that hold no object clear of the fingers fail here, not at the first reset
            random_object(np.random.default_rng(0), self._fits, self.random_ranges)

        N, n = self.N, self.n
        self.action_space = spaces.Box(-1.0, 1.0, (2 * self.Np,), dtype=np.float32)
        layout = ObservationLayout(N, n, 2 * self.Np, self.part_fingers, self.plan.phi,
                                   self.plan.torque, self.m_grasp, self.lookahead)
        self.obs_layout = layout
        self.obs_slices: dict[str, slice] = layout.slices
        self._obs_lo, self._obs_hi = layout.lo, layout.hi
        self.observation_space = spaces.Box(self._obs_lo, self._obs_hi, dtype=np.float32)
        self.monitor = GraspPetriNet(len(self.part_fingers), choose=aot.pick)
        self._renderer = None     # the FrameRenderer, made at the first render()
        self._window = None  # render_mode="human": (figure, image)
        o = L.offsets(N)
        self._obs_src, self._obs_scale = layout.src, layout.scale
        self._obs_plan, self._i_phase, self._ix = layout.plan, layout.i_phase, layout.ix
        self._stroke_p = self.stroke[self.part_joints]
        self._mrange_p = self.m_range[self.part_joints]
        self._iota_p = np.arange(self.Np, dtype=np.int64)
        self._mgrasp_parr = self.m_grasp[self.part_joints]
        self._sl_cf = slice(finger_contacts_at(N), finger_contacts_at(N) + n)
        lay = np.zeros(E.NLAY, np.int64)
        lay[E.LAY_OX], lay[E.LAY_OY], lay[E.LAY_PUSH] = o["ox"], o["oy"], o["push"]
        lay[E.LAY_CF], lay[E.LAY_MHAT] = finger_contacts_at(N), C_MHAT * N
        e_uv = E.NE_SCALARS
        self._sl_uv = slice(e_uv, e_uv + N)
        self.task = GraspTask(self.weights, params.metrics, self.plan.torque, self.m_grasp,
                              self.packed.finger_of, self.part_fingers, N, n)
        # scratch of the compiled sample (every entry is written before it is read), made once
        self._ws = Workspace(N, n, self.packed.first, L.state_size(N))
        self._noisy = self.noise[0] > 0.0 or self.noise[1] > 0.0
        # the fixed tables of `episode.step_sample`; the plan's arrays are read-only, these
        # copies writeable like every other argument, as they are after unpickling (aot.pick
        # takes the compiled step only for the types it was built for)
        P = self.packed
        self._tables = E.StepTables(
            J=P.joint, Jd=self._J_det, F=P.finger, S=P.scalar, finger_of=P.finger_of,
            first=P.first, ideal=self.detection == "ideal", stroke_p=self._stroke_p,
            mrange_p=self._mrange_p, part_joints=self.part_joints,
            plan_phi=np.array(self.plan.phi, order="C"),
            plan_m=np.array(self.plan.torque, order="C"), part_fingers=self.part_fingers,
            mgrasp_p=np.ascontiguousarray(self._mgrasp_parr), w=self.task.table, lay=lay,
            src=self._obs_src, scale=self._obs_scale, i_phase=self._i_phase,
            obs_plan=self._obs_plan, ix=self._ix, lo=self._obs_lo, hi=self._obs_hi)
        self._hist_cols = self._history_columns()
        # the episode's arrays, updated in place by the compiled step (reset() fills them)
        self._ep = np.zeros(E.episode_size(N, n))
        self._hist = np.zeros((self.k_max, E.history_width(N, n, len(self.part_fingers))))
        self._queue = np.zeros((self.detection_delay, n))
        self._flags = np.zeros((2, n), bool)  # detected and true contact per finger (finish)
        self._x_before = np.zeros(L.state_size(N))
        self._cs_before = np.zeros(control_state_size(N, n))
        self._phi_s, self._m_s = np.zeros(N), np.zeros(N)
        self._noise_phi, self._noise_p = np.zeros(N), np.zeros(N)
        self._prev_action = np.zeros(self.action_space.shape, np.float32)
        # the action as the compiled step reads it (float64), and the shape `step` accepts
        self._action = np.zeros(self.action_space.shape)
        self._action_shape = self.action_space.shape
        self._obs_out = np.zeros(self._obs_lo.shape, np.float32)
        # what reset starts from: the plan's first references as an action, and (object, O, x,
        # cs) of the last object reset with
        q = self.part_joints
        self._prev_start = self.reference_to_action(self.plan.phi[0][q], self.plan.torque[0][q])
        self._start = None
        # the state arrays exist from the start (reset fills them in place), so the compiled
        # step's bundles are bound once here
        self._x, self._cs = np.zeros(L.state_size(N)), np.zeros(control_state_size(N, n))
        self._O = np.zeros(L.NO)
        self._started = False
        self._bind()

    # ----------------------------------------------------------------- helpers
    @staticmethod
    def _check_noise(sensor_noise):
        if sensor_noise is False or sensor_noise is None:
            return (0.0, 0.0)
        if sensor_noise is True:
            return DEFAULT_NOISE
        try:
            s_phi, s_p = sensor_noise
        except (TypeError, ValueError):
            raise ValueError("sensor_noise must be False, True or a pair (sigma_angle_rad, "
                             f"sigma_pressure_pa), got {sensor_noise!r}") from None
        return (check_range("sensor_noise[0] (rad)", s_phi, 0.0, 0.1),
                check_range("sensor_noise[1] (Pa)", s_p, 0.0, 1e5))

    def _resolve_scenario(self, scenario):
        obj = resolve(scenario)
        if obj == "random":
            return obj
        self._check_clear(obj)
        return obj

    def _object_row(self, obj: ObjectParams) -> np.ndarray:
        """The object's kernel row with the step multiple its contact needs."""
        O = object_array(obj)
        O[L.O_SUBSTEPS] = substep_factor(self.packed.joint, self.packed.scalar, O,
                                         self.params.sim.substeps_clear)
        return O

    def _check_step_count(self) -> None:
        """Refuse a gripper whose contact would need more than MAX_STEPS RK4 steps a sample
        with the stiffest, most damped and lightest object ObjectParams accepts."""
        worst = self._object_row(ObjectParams(mass=1e-3, stiffness=1e5, damping=50.0))
        steps = int(self.params.sim.substeps) * int(worst[L.O_SUBSTEPS])
        if steps > MAX_STEPS:
            raise ValueError(f"GripperParams: the contact with the stiffest accepted object "
                             f"needs {steps} RK4 steps a sample (docs/model.md, section 5), at "
                             f"most {MAX_STEPS} are accepted: heavier links or a shorter "
                             "SimParams.sample_time")

    def _fits(self, obj: ObjectParams) -> bool:
        x0 = initial_state(self.params, obj)
        return bool(np.all(finger_clearance(self.params, x0[:self.N], obj.position,
                                            obj.radius) > 1e-3))

    def _check_clear(self, obj: ObjectParams) -> None:
        if not self._fits(obj):
            raise ObjectOverlapError(
                f"the object (radius {obj.radius} m at {obj.position} m) overlaps or touches an "
                "open finger at the start (clearance must be > 1 mm)")

    def reference_to_action(self, phi_s, m_s) -> np.ndarray:
        """Physical references of the participating joints -> action in [-1, 1] (float32)."""
        phi_s = np.asarray(phi_s, dtype=float)
        m_s = np.asarray(m_s, dtype=float)
        st = self.stroke[self.part_joints]
        a = np.concatenate([2.0 * phi_s / st - 1.0, m_s / self.m_range[self.part_joints]])
        return a.astype(np.float32)

    def action_to_reference(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Action (or a batch of actions along the last axis) -> (phi_s, M_s) of the
        participating joints."""
        a = np.asarray(action, dtype=float)
        if a.ndim == 0 or a.shape[-1] != 2 * self.Np:
            raise ValueError(f"action must have {2 * self.Np} entries along its last axis, got "
                             f"shape {a.shape}")
        A = np.ascontiguousarray(a.reshape(-1, 2 * self.Np))
        phi = np.empty((A.shape[0], self.Np))
        m = np.empty((A.shape[0], self.Np))
        enc.map_action_rows(A, self._stroke_p, self._mrange_p, self._iota_p, phi, m)
        shape = a.shape[:-1] + (self.Np,)
        return phi.reshape(shape), m.reshape(shape)

    def _action_copy(self, action) -> np.ndarray:
        """The action as a float64 copy of the action space's shape (not yet clipped)."""
        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action must be real numbers, got dtype {a.dtype}")
        return a.astype(np.float64)

    def _check_action(self, action) -> np.ndarray:
        """The action as a float64 copy clipped to [-1, 1]; ValueError where it is not finite
        (the compiled step makes the same check itself, without this call)."""
        a = self._action_copy(action)
        if not self._clip_fn(a):
            raise ValueError(BAD_ACTION)
        return a

    # ----------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            unknown = set(options) - {"scenario"}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; accepted: "
                                 "['scenario']")
            if "scenario" in options:
                self._scenario = self._resolve_scenario(options["scenario"])
        if self._scenario == "random":
            self.object = random_object(self.np_random, self._fits, self.random_ranges)
        else:
            self.object = self._scenario
        if self._start is None or self._start[0] is not self.object:
            # the start of an episode with this object (the same for every reset with it)
            x = initial_state(self.params, self.object)
            self._start = (self.object, self._object_row(self.object), x,
                           new_control_state(self.N, self.n, x[:self.N]))
        _, O, x, cs = self._start
        # in place: the compiled step's bundles hold these arrays, and binding them anew
        # (_bind: every array's type checked against the compiled module's) would cost two
        # thirds of a reset
        self._O[:], self._x[:], self._cs[:] = O, x, cs
        self._started = True
        self._v0_total = float(self._x[2 * self.N:3 * self.N].sum())
        self._phi_s[:] = self.plan.phi[0]
        self._m_s[:] = self.plan.torque[0]
        self._noise_phi[:] = 0.0
        self._noise_p[:] = 0.0
        self._queue[:] = 0.0
        self._flags[:] = False
        self.monitor.reset()
        self._prev_action[:] = self._prev_start
        self._obj0 = np.array(self.object.position)
        self._obj0_xy = tuple(self.object.position)
        self._ep[:] = 0.0
        self._ep[E.E_OBJ_X], self._ep[E.E_OBJ_Y] = self._obj0
        self._failure = None
        self._hist[:] = 0.0
        info = {
            "plan": {"t": self.plan.t.copy(), "phi_r": self.plan.phi.copy(),
                     "m_r": self.plan.torque.copy(), "k_pc": self.plan.k_pc.copy(),
                     "k_pde": self.plan.k_pde.copy(), "k_max": self.k_max,
                     "participating_joints": self.part_joints.copy()},
            "object": self._object_info(),
        }
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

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

    def _bind(self) -> None:
        """The per-env arrays of `episode.step_sample` (its StepState). Rebuilt whenever an
        array is replaced (construction, set_state, unpickling)."""
        ws = self._ws
        m = self.monitor
        self._state = E.StepState(
            x=self._x, cs=self._cs, O=self._O, noise_phi=self._noise_phi,
            noise_p=self._noise_p, uv_new=ws.uv_new, cw=ws.cw, sc=ws.sc, aux=ws.aux,
            stages=ws.stages, out=ws.out, x_before=self._x_before, cs_before=self._cs_before,
            phi_s=self._phi_s, m_s=self._m_s, ep=self._ep, phase=m.phase,
            reached=m.reached_mask, k_sp=m.k_sp, contact=m.contact, flags=self._flags,
            queue=self._queue, hist=self._hist, prev=self._prev_action, obs=self._obs_out)
        self._call_args = (self._action, self._state, self._tables)
        # views into the arrays the step writes, which `step` copies into the info dict (slicing
        # them anew on every step was a quarter of the info's cost)
        ep = self._ep
        self._info_views = (ep[E.E_OBJ_X:E.E_OBJ_Y + 1], self._flags[1], self._flags[0],
                            self.monitor.phase, ep[self._sl_uv], ep[:E.NE_SCALARS])
        # the ahead-of-time entry points where they were built for these arrays (compiled.aot)
        calls = self._kernel_calls()
        self._step_fn = aot.pick("step_sample", E.step_sample, calls["step_sample"])
        self._clip_fn = aot.pick("clip_action", enc.clip_action, calls["clip_action"])
        self._observe_fn = aot.pick("observe", E.observe, calls["observe"])

    @property
    def hold_samples(self) -> int:
        """The planned hold: samples at the full grasp torque (the task's)."""
        return self.task.hold_samples

    @property
    def step_state(self) -> E.StepState:
        """The arrays the compiled step reads and writes (`episode.StepState`); the vector env
        batches them. Its arrays change in place, and are replaced by set_state."""
        return self._state

    @property
    def step_tables(self) -> E.StepTables:
        """What the compiled step only reads (`episode.StepTables`)."""
        return self._tables

    def _kernel_calls(self) -> dict:
        """name -> arguments of each jitted function this env calls from Python (`aot.EXPORTS`);
        the action buffer stands for what _check_action makes of any action (a float64 array of
        its shape); `compiled.build` compiles the exports for these types."""
        return {"step_sample": self._call_args,
                "observe": self._observe_args(self._obs_lo, self._obs_hi, self._obs_out),
                "clip_action": (self._action,)}

    def _observe_args(self, lo, hi, out) -> tuple:
        return (self._ep, self._cs, self.monitor.phase, self._prev_action, self._obs_src,
                self._obs_scale, self._i_phase, self._obs_plan, self._ix, lo, hi, out)

    @property
    def k(self) -> int:
        """Samples taken in this episode."""
        return int(self._ep[E.E_K])

    def _object_info(self) -> dict:
        o = self.object
        return {"radius": o.radius, "position": tuple(o.position), "mass": o.mass,
                "stiffness": o.stiffness, "static_friction": o.static_friction}

    def step(self, action):
        # one compiled call (episode.step_sample) does the work; FluidGripVectorEnv runs the
        # same function over its batch, so what is left here is what has to be Python
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self.integrator == "rk4":
            a = self._action
            if (type(action) is np.ndarray and action.shape == self._action_shape
                    and (action.dtype is F32 or action.dtype is F64)):
                # the common case (a policy's or the plan's array) without _action_copy's new
                # array: a third of its cost
                a[:] = action
            else:
                a[:] = self._action_copy(action)
            # the noise is drawn only for a valid action: the step checks it before anything
            # else, so a rejected action leaves the env and its RNG as they were
            if self._noisy:
                if not np.isfinite(a).all():
                    raise ValueError(BAD_ACTION)
                self._draw_noise()
            status = self._step_fn(*self._call_args)
            failed = False
            if status:  # not E.STEP_OK, which is 0
                if status == E.STEP_BAD_ACTION:
                    raise ValueError(BAD_ACTION)
                failed = True
        else:
            a = self._check_action(action)
            if self._noisy:
                self._draw_noise()
            failed = self._step_radau(a)
        if failed:
            self._failure = FAILURES[float(self._ep[E.E_OK])]
        obj, touch, contact, phase, uv, scalars = self._info_views
        # one conversion for every scalar the step returns (ep's head, `episode` layout); the
        # indices are this module's names for E's, one lookup each instead of two
        ep = scalars.tolist()
        dev, valve, pump, move, grasp, hold, release = ep[E_TERMS:]
        info = {
            "object_position": obj.copy(),
            "true_contact": touch.copy(),
            "contact": contact.copy(),
            "phase": phase.copy(),
            "u_p": ep[E_UP],
            "u_v": uv.copy(),
            # a literal costs a third of dict(zip(E.TERMS, ...)); its keys are E.TERMS, in order
            # (tests/test_episode.py)
            "reward_terms": {"deviation": dev, "valve": valve, "pump": pump, "movement": move,
                             "grasp": grasp, "hold": hold, "release": release},
        }
        if failed:
            info["failure"] = self._failure
        # the criteria of the episode so far, on every step: a TimeLimit shorter than the plan
        # ends an episode the env cannot see end, and its last info must carry them too
        info.update(self.task.criteria(self._ep, self.monitor.reached_mask, self._obj0_xy))
        if self.render_mode == "human":
            self.render()
        # the plan is over at k_max: the episode is truncated there whatever the TimeLimit
        return (self._obs_out.copy(), ep[E_REWARD], failed, not failed and ep[E_K] >= self.k_max,
                info)

    def _draw_noise(self) -> None:
        self._noise_phi[:] = self.np_random.normal(0.0, self.noise[0], self.N)
        self._noise_p[:] = self.np_random.normal(0.0, self.noise[1], self.N)

    def _step_radau(self, a) -> bool:
        """step_sample with scipy's Radau for the plant (the fidelity reference)."""
        from fluidgrip_env.plant.reference import integrate_sample_radau

        st, t = self._state, self._tables
        E.prepare(a, self.k, t.stroke_p, t.mrange_p, t.part_joints, t.plan_phi, t.plan_m,
                  st.phi_s, st.m_s)
        st.x_before[:] = st.x
        st.cs_before[:] = st.cs
        up = control(st.cs, t.J, t.S, t.finger_of, st.phi_s, st.m_s, st.uv_new, st.cw)
        uv_prev = st.cs[C_VALVE * self.N:(C_VALVE + 1) * self.N].copy()
        integrate_sample_radau(st.x, t.J, t.F, t.S, st.O, t.first, up, uv_prev, st.uv_new,
                               st.sc, st.aux)
        measure_step(st.x, st.cs, t.J, t.Jd, t.S, st.O, t.finger_of, t.first, st.phi_s, st.m_s,
                     up, t.ideal, st.noise_phi, st.noise_p, st.uv_new, st.cw, st.sc, st.aux,
                     st.out)
        failed = E.finish(a, st, t)
        E.observe(st.ep, st.cs, st.phase, st.prev, t.src, t.scale, t.i_phase, t.obs_plan, t.ix,
                  t.lo, t.hi, st.obs)
        return failed

    def episode_metrics(self) -> dict:
        """The paper's criteria for the episode so far (Tables III/IV columns), and success
        (`metrics.episode_criteria`)."""
        return self.task.criteria(self._ep, self.monitor.reached_mask, self._obj0_xy)

    def history(self) -> dict:
        """Recorded signals of the current episode as arrays (for plots and metrics)."""
        kk = min(self.k, self.k_max)
        return {name: self._hist[:kk, col].astype(dtype)
                for name, (col, dtype) in self._hist_cols.items()}

    def _obs(self) -> np.ndarray:
        out = np.empty(self._obs_lo.shape, np.float32)
        self._observe_fn(*self._observe_args(self._obs_lo, self._obs_hi, out))
        return out

    def _encode(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The observation clipped to [lo, hi] (float32 arrays; +-inf: unclipped, which
        `diagnostics.measure` reads to see what clipping hides; the bounds' types decide
        whether the compiled observe fits, so it is picked here)."""
        out = np.empty(self._obs_lo.shape, np.float32)
        args = self._observe_args(lo, hi, out)
        aot.pick("observe", E.observe, args)(*args)
        return out

    # ----------------------------------------------------------------- state
    def get_state(self) -> dict:
        """A plain, deep-copied snapshot: plant, controller/detection, monitor, episode, RNG."""
        return {
            "x": self._x.copy(), "cs": self._cs.copy(), "v0": self._v0_total,
            "object": self.object, "monitor": self.monitor.state(), "episode": self._ep.copy(),
            "obj0": self._obj0.copy(), "prev_action": self._prev_action.copy(),
            "phi_s": self._phi_s.copy(), "m_s": self._m_s.copy(), "history": self._hist.copy(),
            "flag_queue": self._queue.copy(), "rng": self.np_random.bit_generator.state,
        }

    def set_state(self, s: dict) -> None:
        """Restore a snapshot of `get_state()`. Every entry is checked (keys, types, shapes,
        dtypes, finiteness, the object's fit) before anything changes, so a bad snapshot leaves
        the env as it was. This is the unwrapped env's method: on a `gym.make` env use
        `fluidgrip_env.set_state(env, s)`, which also restores the TimeLimit's step count."""
        self._check_state(s)
        self.object = s["object"]
        self._O = self._object_row(self.object)
        self._x = np.array(s["x"], dtype=np.float64)
        self._v0_total = float(s["v0"])
        self._cs = np.array(s["cs"], dtype=np.float64)
        self.monitor.set_state(s["monitor"])
        self._ep[:] = s["episode"]
        self._obj0 = np.array(s["obj0"], dtype=np.float64)
        self._obj0_xy = tuple(self._obj0.tolist())
        self._prev_action[:] = s["prev_action"]
        self._phi_s[:], self._m_s[:] = s["phi_s"], s["m_s"]
        self._hist[:] = s["history"]
        self._noise_phi[:] = 0.0
        self._noise_p[:] = 0.0
        self._queue[:] = s["flag_queue"]
        self._failure = None
        self.np_random.bit_generator.state = s["rng"]
        self._started = True
        self._bind()

    def _check_state(self, s) -> None:
        """ValueError/TypeError naming the first bad entry of a snapshot; changes nothing."""
        if not isinstance(s, dict):
            raise TypeError(f"state must be a dict from get_state(), got {type(s).__name__}")
        # the shapes of x and cs from their roll-back copies, which exist before any reset
        arrays = {"x": self._x_before, "cs": self._cs_before, "episode": self._ep,
                  "obj0": np.zeros(2),
                  "prev_action": self._prev_action, "phi_s": self._phi_s, "m_s": self._m_s,
                  "history": self._hist, "flag_queue": self._queue}
        keys = {*arrays, "v0", "object", "monitor", "rng"}
        if set(s) != keys:
            raise ValueError(f"state needs exactly the keys {sorted(keys)}; missing "
                             f"{sorted(keys - set(s))}, unknown {sorted(set(s) - keys)}")
        for name, ref in arrays.items():
            a = s[name]
            if not isinstance(a, np.ndarray) or a.dtype != ref.dtype or a.shape != ref.shape:
                got = (f"{a.dtype}{a.shape}" if isinstance(a, np.ndarray)
                       else type(a).__name__)
                raise ValueError(f"state[{name!r}] must be a {ref.dtype} array of shape "
                                 f"{ref.shape}, got {got}")
            if not np.isfinite(a).all():
                raise ValueError(f"state[{name!r}] must be finite (no NaN or inf)")
        check_range("state['v0']", s["v0"], 0.0, math.inf, hi_open=True)
        obj = s["object"]
        if not isinstance(obj, ObjectParams):
            raise TypeError(f"state['object'] must be ObjectParams, got {type(obj).__name__}")
        if not self._fits(obj):
            raise ValueError("state['object'] overlaps or touches an open finger")
        self.monitor.check_state(s["monitor"], self.k_max)
        k = s["episode"][E.E_K]
        if not (k == int(k) and 0 <= k <= self.k_max):
            raise ValueError(f"state['episode'] holds the sample count {k}, accepted "
                             f"0..{self.k_max}")
        probe = type(self.np_random.bit_generator)()
        try:
            probe.state = s["rng"]
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f"state['rng'] is no {type(probe).__name__} state: {exc}") from None

    # ----------------------------------------------------------------- render
    def render(self):
        """rgb_array: the frame (height, width, 3) uint8 (`viz.frame`: fingers, object, detected
        contacts, each finger's phase, chamber and line pressures, pump command, time); human:
        the same frame in a matplotlib window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to "
                            "gym.make('FluidGrip-v3', render_mode='rgb_array')")
            return None
        from fluidgrip_env.envs.episode import E_UP
        from fluidgrip_env.plant.dynamics import SC_PA
        from fluidgrip_env.viz.frame import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.params, self.width, self.height)
        o = L.offsets(self.N)
        cf = finger_contacts_at(self.N)
        phases = np.zeros(self.n, np.int64)
        phases[self.part_fingers] = self.monitor.phase
        frame = self._renderer.frame(
            self._x[:self.N], (self._x[o["ox"]], self._x[o["oy"]]), self.object.radius,
            self._cs[cf:cf + self.n] > 0.5, phases, self._ws.sc[SC_PA, :self.N],
            self._x[o["p_line"]], self._ep[E_UP], self.k / self.k_max)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig = plt.figure(figsize=(self.width / 100, self.height / 100), dpi=100)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        else:
            self._window[1].set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self):
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
        self._renderer = self._window = None

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_renderer"] = d["_window"] = None
        # references into the other arrays, and the functions picked for them: rebuilt on unpickling
        d["_state"] = d["_call_args"] = d["_info_views"] = None
        d["_step_fn"] = d["_clip_fn"] = d["_observe_fn"] = None
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._bind()


def set_state(env: gym.Env, state: dict) -> None:
    """Restore `state` (from `env.unwrapped.get_state()`) into a `gym.make` env: the unwrapped
    env's state, the TimeLimit's step count (the snapshot's sample count) and OrderEnforcing's
    reset flag. Other wrappers keep their own state (a frame stack, running statistics)."""
    from gymnasium.wrappers import OrderEnforcing, TimeLimit

    u = env.unwrapped
    if not isinstance(u, FluidGripEnv):
        raise TypeError(f"env must wrap a FluidGripEnv, got {type(u).__name__}")
    u.set_state(state)
    w = env
    while isinstance(w, gym.Wrapper):
        if isinstance(w, TimeLimit):
            w._elapsed_steps = u.k
        elif isinstance(w, OrderEnforcing):
            w._has_reset = True
        w = w.env
