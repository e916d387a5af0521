"""The physics under the env, and nothing above it: what dm_control calls `Physics`.

`GraspSimulation` is the gripper of `params` with its low-level controller and the contact
detection (paper Fig. 4, below w_s): the packed tables the kernels read, the plant's and the
controller's state (`layout.STATE`, `control.layout.CONTROL`), the object, the sensors' noise
and the scratch of one sample (`sample.Workspace`). It knows no plan beyond the grasp torque the
controller is sized for, no task and no observation: `envs.core.EnvCore` composes it with them
into the compiled step. It draws no random numbers: the object and the noise come from the
caller's generator (the env's `np_random`).
"""

from __future__ import annotations

import math

import numpy as np

from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.layout import STATE
from fluidgrip_env.params import ObjectParams, check_range
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.dynamics import SC_PA
from fluidgrip_env.plant.kinematics import finger_clearance
from fluidgrip_env.plant.packing import object_array, pack
from fluidgrip_env.plant.state import initial_state
from fluidgrip_env.simulation.sample import FAILURES, Workspace, new_control_state, substep_factor

DEFAULT_NOISE = (0.1 * math.pi / 180.0, 200.0)  # sigma of angle (rad) and pressure (Pa) sensors
MAX_STEPS = 20_000      # RK4 steps a sample (the worst accepted object needs ~3200)


class ObjectOverlapError(ValueError):
    """The object touches or overlaps an open finger at the start: no grasping task."""


def noise_of(sensor_noise) -> tuple[float, float]:
    """The sensor noise sigmas (rad, Pa) of the env's `sensor_noise` argument."""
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


class GraspSimulation:
    """The plant, controller, detection and sensing of `config` (an `envs.config.EnvConfig`,
    checked when made): its gripper `params`, its controller sized for the plan's
    `grasp_torque` (one per joint, N m), the contact `detection` ("model" or "ideal", with
    `detection_delay` samples and the actuator model off by `detector_model_error`), the
    `sensor_noise` sigmas and the `integrator` ("rk4", or scipy's "radau" as the fidelity
    reference)."""

    # its entries in an env's snapshot (EnvCore.get_state)
    STATE_KEYS = ("x", "cs", "v0", "object", "obj0", "flag_queue", "params")

    def __init__(self, config, grasp_torque: np.ndarray):
        self.config = config
        # the config's values, as attributes: the step reads the integrator and the noise
        self.params = params = config.params
        self.detection = config.detection
        self.integrator = config.integrator
        self.detection_delay = config.detection_delay
        self.detector_model_error = config.detector_model_error
        self.noise = config.sensor_noise
        self.noisy = config.noisy
        self.packed = P = pack(params, grasp_torque)
        self._check_step_count()
        # the detector's actuator model: elastic return torque off by the model error
        self.J_det = P.joint.copy()
        self.J_det[:, L.J_TAU0] *= 1.0 + self.detector_model_error
        self.J_det[:, L.J_KE] *= 1.0 + self.detector_model_error
        self.N = N = params.n_joints
        self.n = n = len(params.fingers)
        self.stroke = np.array([j.stroke for j in params.joints()])
        # the state arrays exist from the start (start() fills them in place), so that the
        # compiled step's bundles can be bound to them once
        self.ws = Workspace(N, n, P.first, STATE.size(N))
        self.x, self.cs = np.zeros(STATE.size(N)), np.zeros(CONTROL.size(N, n))
        self.O = np.zeros(L.NO)
        self.x_before = np.zeros(STATE.size(N))
        self.cs_before = np.zeros(CONTROL.size(N, n))
        self.noise_phi, self.noise_p = np.zeros(N), np.zeros(N)
        self.queue = np.zeros((self.detection_delay, n))  # the delayed detection's flags
        self.object = None
        self.failure = None
        self._start = None

    # ----------------------------------------------------------------- objects
    def object_row(self, obj: ObjectParams) -> np.ndarray:
        """The object's kernel row with the step multiple its contact needs."""
        O = object_array(obj)
        O[L.O_SUBSTEPS] = substep_factor(self.packed.joint, self.packed.scalar, O,
                                         self.params.sim.substeps_clear)
        return O

    def _check_step_count(self) -> None:
        """Refuse a gripper whose contact would need more than MAX_STEPS RK4 steps a sample
        with the stiffest, most damped and lightest object ObjectParams accepts."""
        worst = self.object_row(ObjectParams(mass=1e-3, stiffness=1e5, damping=50.0))
        steps = int(self.params.sim.substeps) * int(worst[L.O_SUBSTEPS])
        if steps > MAX_STEPS:
            raise ValueError(f"GripperParams: the contact with the stiffest accepted object "
                             f"needs {steps} RK4 steps a sample (docs/model.md, section 5), at "
                             f"most {MAX_STEPS} are accepted: heavier links or a shorter "
                             "SimParams.sample_time")

    def fits(self, obj: ObjectParams) -> bool:
        """Whether `obj` is clear (> 1 mm) of every open finger."""
        x0 = initial_state(self.params, obj)
        return bool(np.all(finger_clearance(self.params, x0[:self.N], obj.position,
                                            obj.radius) > 1e-3))

    def check_clear(self, obj: ObjectParams) -> None:
        """ObjectOverlapError where `obj` touches or overlaps an open finger."""
        if not self.fits(obj):
            raise ObjectOverlapError(
                f"the object (radius {obj.radius} m at {obj.position} m) overlaps or touches an "
                "open finger at the start (clearance must be > 1 mm)")

    def initial(self, obj: ObjectParams) -> tuple:
        """(O, x, cs) an episode with `obj` starts from: its kernel row, the plant's and the
        controller's state (the same arrays for every start with `obj`; copy, do not change)."""
        if self._start is None or self._start[0] is not obj:
            x = initial_state(self.params, obj)
            self._start = (obj, self.object_row(obj), x, new_control_state(self.N, self.n,
                                                                           x[:self.N]))
        return self._start[1:]

    def start(self, obj: ObjectParams) -> None:
        """Make `obj` the episode's object (its state filled in by the caller, from `initial`)."""
        self.object = obj
        self.v0_total = float(STATE.views(self.x, self.N)["volume"].sum())
        self.obj0 = np.array(obj.position)
        self.failure = None

    def draw_noise(self, rng, noise_phi, noise_p) -> None:
        """This sample's sensor noise from `rng` into the arrays given."""
        noise_phi[:] = rng.normal(0.0, self.noise[0], self.N)
        noise_p[:] = rng.normal(0.0, self.noise[1], self.N)

    def fail(self, code: float) -> None:
        """Name the bound the last sample passed (`sample.FAILURES`, by its code)."""
        self.failure = FAILURES[code]

    # ----------------------------------------------------------------- reading
    def readings(self) -> dict:
        """The physics now, by name (copies): the true joint angles (rad), the object's position
        (m), the detected contact per finger, the chamber pressures and the line pressure (Pa,
        true)."""
        x = STATE.views(self.x, self.N)
        return {"angles": x["phi"].copy(), "object_position": (float(x["ox"][0]),
                                                              float(x["oy"][0])),
                "contacts": CONTROL.views(self.cs, self.N, self.n)["contact"] > 0.5,
                "chamber_pressures": self.chamber_pressures(),
                "line_pressure": float(x["p_line"][0])}

    def chamber_pressures(self, x: np.ndarray | None = None) -> np.ndarray:
        """Each chamber's pressure (Pa, eq. 14) in the state `x` (default: now), from its fluid
        volume and joint angle; from the state, not the kernel's scratch, so that it holds
        after a failed sample was rolled back."""
        v = STATE.views(self.x if x is None else x, self.N)
        J, phi = self.packed.joint, v["phi"]
        geometric = J[:, L.J_V0] + J[:, L.J_A0] * (phi - 0.5 * J[:, L.J_TAPER_RATE] * phi * phi)
        return np.maximum((v["volume"] - geometric) * J[:, L.J_CA_INV],
                          self.packed.scalar[L.S_PMIN])

    def sample_pressures(self) -> np.ndarray:
        """Each chamber's pressure (Pa) as the last sample's final evaluation of the plant
        computed it (a copy of the kernel's scratch: before a failed sample's rollback)."""
        return self.ws.sc[SC_PA, :self.N].copy()

    # ----------------------------------------------------------------- state
    def get_state(self) -> dict:
        """Its part of a snapshot (`STATE_KEYS`), deep-copied."""
        return {"x": self.x.copy(), "cs": self.cs.copy(), "v0": self.v0_total,
                "object": self.object, "obj0": self.obj0.copy(),
                "flag_queue": self.queue.copy(), "params": self.params}

    def restore(self, s: dict) -> None:
        """Its part of a snapshot, checked by `check_state`."""
        self.object = s["object"]
        self.O[:] = self.object_row(self.object)
        self.x[:] = s["x"]
        self.v0_total = float(s["v0"])
        self.cs[:] = s["cs"]
        self.obj0 = np.array(s["obj0"], dtype=np.float64)
        self.noise_phi[:] = 0.0
        self.noise_p[:] = 0.0
        self.queue[:] = s["flag_queue"]
        self.failure = None

    def check_state(self, s: dict) -> None:
        """ValueError/TypeError naming the first bad entry of its part of a snapshot `s`
        (the caller has checked that every key is there); changes nothing."""
        arrays = {"x": self.x, "cs": self.cs, "obj0": np.zeros(2), "flag_queue": self.queue}
        check_arrays(s, arrays)
        if s["params"] != self.params:
            raise ValueError("state['params']: the snapshot is of an env with other "
                             "GripperParams than this one's")
        v0 = s["v0"]
        if isinstance(v0, bool) or not isinstance(v0, (int, float, np.integer, np.floating)):
            raise TypeError(f"state['v0'] must be a real number, got {v0!r}")
        check_range("state['v0']", v0, 0.0, math.inf, hi_open=True)
        if not (np.abs(s["obj0"]) <= POSITION_BOUND).all():
            raise ValueError(f"state['obj0'] must be an object position within "
                             f"+-{POSITION_BOUND:g} m, got {s['obj0']!r}")
        self.check_physical(s["x"], "state['x']")
        obj = s["object"]
        if not isinstance(obj, ObjectParams):
            raise TypeError(f"state['object'] must be ObjectParams, got {type(obj).__name__}")
        if not self.fits(obj):
            raise ValueError("state['object'] overlaps or touches an open finger")

    def check_physical(self, x: np.ndarray, name: str) -> None:
        """ValueError unless the plant state `x` lies within the bounds a step applies
        (SimParams: chamber and line pressure, joint and object speed), with every angle in
        [-pi, pi], where the kernels' series cosine holds."""
        sim, v = self.params.sim, STATE.views(x, self.N)
        checks = (  # in this order: the pressures are computed from angles already checked
            ("angle", lambda: np.abs(v["phi"]), math.pi, "rad"),
            ("joint speed", lambda: np.abs(v["omega"]), sim.joint_speed_bound, "rad/s"),
            ("chamber pressure", lambda: np.abs(self.chamber_pressures(x)), sim.pressure_bound,
             "Pa"),
            ("line pressure", lambda: np.abs(v["p_line"]), sim.pressure_bound, "Pa"),
            ("object speed", lambda: np.hypot(v["ovx"], v["ovy"]), sim.object_speed_bound,
             "m/s"))
        for what, value_of, bound, unit in checks:
            value = value_of()
            if not (value <= bound).all():
                raise ValueError(f"{name}: {what} {float(value.max()):.3g} {unit} passes its "
                                 f"bound {bound:g} {unit}")
        # what no step leaves: the object within ObjectParams' positions (it moves only where
        # the fingers reach it, within 0.1 m of the origin), no chamber with negative fluid
        position = np.abs(np.concatenate([v["ox"], v["oy"]]))
        if not (position <= POSITION_BOUND).all():
            raise ValueError(f"{name}: object position {float(position.max()):.3g} m from the "
                             f"origin passes its bound {POSITION_BOUND:g} m")
        if not (v["volume"] >= 0.0).all():
            raise ValueError(f"{name}: chamber fluid volume {float(v['volume'].min()):.3g} m³ "
                             "is below 0")


POSITION_BOUND = 0.5  # m, |x| and |y| of an object: ObjectParams' accepted positions


def check_arrays(s: dict, arrays: dict) -> None:
    """ValueError unless each snapshot entry s[name] is a finite array of the dtype and shape
    of arrays[name]."""
    for name, ref in arrays.items():
        a = s[name]
        if not isinstance(a, np.ndarray) or a.dtype != ref.dtype or a.shape != ref.shape:
            got = f"{a.dtype}{a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
            raise ValueError(f"state[{name!r}] must be a {ref.dtype} array of shape "
                             f"{ref.shape}, got {got}")
        if not np.isfinite(a).all():
            raise ValueError(f"state[{name!r}] must be finite (no NaN or inf)")
