"""FluidGrip-v7 (v6, v5, v4): coordinate the fingers of a compliant fluidic gripper grasping a
cylinder.

The Gymnasium glue over the env's core (`core.EnvCore`: the simulation, the task, the
observation and the monitor, stepped by one compiled call): spaces, the RNG, which object each
reset grasps (`objects.ObjectSource`), the infos (`info`), state snapshots and rendering.
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fluidgrip_env.envs.config import EnvConfig
from fluidgrip_env.envs.core import EnvCore
from fluidgrip_env.envs.info import one_step_info, record_slices, reset_info
from fluidgrip_env.envs.objects import ObjectSource
from fluidgrip_env.simulation.physics import DEFAULT_NOISE, ObjectOverlapError
from fluidgrip_env.task import E_K, E_REWARD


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


def _core(name: str) -> property:
    """A read-only property of the env that reads its core's `name`."""
    return property(lambda self: getattr(self.core, name),
                    doc=f"The core's `{name}` (`EnvCore.{name}`).")


def _sim(name: str) -> property:
    """A read-only property of the env that reads the simulation's `name`."""
    return property(lambda self: getattr(self.core.sim, name),
                    doc=f"The simulation's `{name}` (`GraspSimulation.{name}`).")


class FluidGripEnv(gym.Env):
    r"""
    ## Description
    A planar two-finger (thumb, forefinger) elastic gripper driven by flexible fluidic actuators
    closes on a deformable cylinder lying on a table, as in Section III of "Low-level finger
    coordination ..." (the paper cited in the README). One reversible pump feeds all actuator
    chambers through one on/off valve per joint. The env owns the low-level controller (per
    joint position or torque control, a nonlinear PI pump controller) and the model-based
    contact detection; the agent is the *coordination layer* above them: at every sample it
    chooses the modified reference w_s = (phi_s, M_s) of the participating joints. Passing the
    plan through unchanged (w_s = w_r) is the uncoordinated grasp; the paper's Petri net with
    Table I is one scripted policy (`fluidgrip_env.policies.PetriNetCoordination`). A step is
    one sample t_a (v7 and v6: 0.1 s; v5 and v4: 50 ms); an episode is the plan's 3.5 s,
    k_max = 35 (v7, v6) or 70 samples.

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
    - `movement` [-10 x]: object displacement this sample, cm (a shove of 5 mm costs as much
      as the release bonus);
    - `grasp` [+5]: once, when every participating finger reaches phase 3;
    - `hold` [+0.2 x]: per sample in phase 3, for at most the plan's hold (0.7-0.75 s), the mean
      over joints of exp(-((M_hat - M_grasp)/M_grasp)^2);
    - `release` [+5]: once, when all reach phase 5 after phase 3 with a good grasp: the
      planned hold kept, the object moved at most `MetricParams.move_bound`, no
      participating finger touching it (`is_success` judged at the release).
    Each term (already weighted) is in `info["reward_terms"]`; the reward is their sum.

    ## Info
    Every step: `object_position` (m, true, array (2,)), `true_contact` and `contact` (detected)
    per finger, `phase` (the monitor's current phase per participating finger), `u_p`, `u_v`
    (the valve commands: 0 or 1, the duty with `ControllerParams.valve_min_duty` < 1),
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
    hold less its slack (`env.unwrapped.hold_needed`: of the plan's samples at the full grasp
    torque, `hold_samples`, 7 in v7 and v6 and 15 in v5 and v4, all but
    round(`MetricParams.hold_slack` / t_a): 6 in v7) samples with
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
    - Truncation: at the plan's end, k_max samples (35 in v7 and v6, 70 in v5 and v4), by the env
      itself, or earlier by a shorter TimeLimit. The registration's is the id's k_max
      (`versions.episode_steps`); with `params` of another sample time pass
      `max_episode_steps=episode_steps(params)` to `gym.make`, as `evaluate` and `train` do.

    ## Arguments
    Each is checked when the env is made (a one-line error naming it and its range); all but
    `render_mode` are kept, checked and frozen, as `env.unwrapped.config` (`EnvConfig`).

    | Parameter        | Type                     | Default  | Description                         |
    |------------------|--------------------------|----------|-------------------------------------|
    | `scenario`       | int, str, ObjectParams, dict | "random" | "random" (`random_ranges`), |
    |                  |                          |          | 1-6 (Table II), an object           |
    | `render_mode`    | str or None              | None     | "rgb_array" or "human"              |
    | `params`         | GripperParams            | the id's | hand, hydraulics, controller, plan; |
    |                  |                          |          | `fluidgrip_env.PARAMS[id]` (v4: the |
    |                  |                          |          | defaults, `GripperParams()`)        |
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
    50-200 g, k_r 500-2000 N/m, mu_s 0.3-0.5, mu_k = min(0.3, 0.75 mu_s)) unless
    `random_ranges` overrides a range. The
    paper's scenarios are `scenario=1` ... `6`.

    ```python
    >>> import gymnasium as gym, fluidgrip_env
    >>> env = gym.make("FluidGrip-v7", scenario=5)
    >>> obs, info = env.reset(seed=0, options={"scenario": 3})
    >>> obs.shape, sorted(info["plan"])[:3]
    ((63,), ['k_max', 'k_pc', 'k_pde'])

    ```

    ## Version History
    - v7: v6 with a controller that holds in a region of its gains (`versions.V7_CHANGES`;
      docs/model.md §2): each valve's pulse sized to its own joint, a bumpless one-sided
      posture hold with a guarded approach, an explicit release (a torque reference within
      `ControllerParams.release_band` of M_grasp counts as zero, below Table I's phase-2 press
      of a fifth of M_grasp) and one sample of slack in the hold criterion
      (`MetricParams.hold_slack`); gains calibrated on the worst case over their +-10 % stencil.
    - v6: v5's structure at a sample time of 0.1 s (35 samples an episode), with the gains and
      pads refitted there (`versions.V6_CHANGES`).
    - v5: the distal joints hold their posture while a finger presses (`PlanParams.hold`), a
      pressing joint's open valve is not read as contact loss, the position loop integrates
      inside its tolerance, with the gains and pads calibrated on them (`versions.V5_CHANGES`).
    - v4: the movement costs 10 per cm instead of 1, so that a policy is not paid to shove the
      object for fewer valve openings; the dynamics are v2's.
    - v3: the release bonus is paid only for a good grasp, so that the return ranks
      policies as `is_success` does; the dynamics are v2's.
    - v2: an object's contact takes more RK4 steps where it is stiff, damped or light; a state
      past a physical bound ends the episode as a failure; the default scenario is "random".
    - v1: position control in detected contact presses with at most M_grasp; one K_R in Q_e;
      `is_success` is a good grasp; the criteria in every step's info.
    - v0: initial version (v0-v3 are retired; CHANGELOG.md has every change).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}
    # the configuration, read through the env: the core and its simulation own it, and it is
    # fixed for the env's life (read-only properties, no copies)
    params, planned_object, plan = _core("params"), _core("planned_object"), _core("plan")
    k_max, N, n = _core("k_max"), _core("N"), _core("n")
    participating, part_fingers = _core("participating"), _core("part_fingers")
    part_joints, Np = _core("part_joints"), _core("Np")
    m_grasp, m_range, monitor = _core("m_grasp"), _core("m_range"), _core("monitor")
    task, obs_layout, lookahead = _core("task"), _core("obs_layout"), _core("lookahead")
    weights = _core("weights")
    packed, stroke, detection = _sim("packed"), _sim("stroke"), _sim("detection")
    integrator, detection_delay = _sim("integrator"), _sim("detection_delay")
    detector_model_error, noise = _sim("detector_model_error"), _sim("noise")

    def __init__(self, scenario="random", *, render_mode: str | None = None,
                 params=None, planned_object=None, detection: str = "model",
                 participating=None, lookahead: int = 3, sensor_noise=False,
                 reward_weights: dict | None = None, integrator: str = "rk4",
                 detection_delay: int = 0, detector_model_error: float = 0.0,
                 random_ranges: dict | None = None, width: int = 480, height: int = 480):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = config = EnvConfig(
            scenario, params=params, planned_object=planned_object, detection=detection,
            participating=participating, lookahead=lookahead, sensor_noise=sensor_noise,
            reward_weights=reward_weights, integrator=integrator,
            detection_delay=detection_delay, detector_model_error=detector_model_error,
            random_ranges=random_ranges, width=width, height=height)
        self.width, self.height = config.width, config.height
        self.random_ranges = dict(config.random_ranges)
        self.core = EnvCore(config)
        self.object_source = ObjectSource(config.scenario, self.random_ranges, self.core.sim)
        self.action_space, self.observation_space = spaces_of(self.core)
        # a recorded video plays in real time: one frame per sample
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.params.sim.sample_time}
        self.obs_slices: dict[str, slice] = self.obs_layout.slices
        self._renderer = None  # the FrameRenderer, made at the first render()
        self._window = None  # render_mode="human": (figure, image), or False with no display
        self._started = False
        self._bind_info()

    def _bind_info(self) -> None:
        # the record the step writes, which `step` reads into the info as one list, and where
        # the info's arrays lie in it
        st = self.core.state
        self._ep = st.ep
        self._info_at = record_slices(self.N, st.flags.shape[1], st.phase.shape[0])
        self._k_max = self.core.k_max  # the step's truncation test, without a property call

    # ----------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.object_source.apply(options)
        obj = self.object_source.draw(self.np_random)
        self.core.start(obj)
        self._started = True
        info = reset_info(self.plan, self.part_joints, obj)
        if self.render_mode == "human":
            self.render()
        return self.core.observation.copy(), info

    def step(self, action):
        # one compiled call (EnvCore.step) does the work; FluidGripVectorEnv runs the
        # same function over its batch, so what is left here is what has to be Python
        if not self._started:
            raise RuntimeError("call reset() before step()")
        core = self.core
        failed = core.step(action, self.np_random if core.sim.noisy else None)
        v = self._ep.tolist()  # the record as the step left it, one conversion
        # the criteria of the episode so far are in every step's info (a TimeLimit shorter than
        # the plan ends an episode the env cannot see end, and its last info must carry them
        # too); the compiled step wrote them (`task.judge`), the info reads them when asked
        info = one_step_info(v, self._info_at)
        if failed:
            info["failure"] = core.failure
        if self.render_mode == "human":
            self.render()
        # the plan is over at k_max: the episode is truncated there whatever the TimeLimit
        return (core.observation.copy(), v[E_REWARD], failed,
                not failed and v[E_K] >= self._k_max, info)

    @property
    def sim(self):
        """The simulation: plant, controller, detection and their state
        (`simulation.physics.GraspSimulation`)."""
        return self.core.sim

    @property
    def object(self):
        """The object of the current episode (ObjectParams)."""
        return self.core.object

    @property
    def k(self) -> int:
        """Samples taken in this episode."""
        return self.core.k

    @property
    def hold_samples(self) -> int:
        """The planned hold: samples at the full grasp torque (the task's)."""
        return self.task.hold_samples

    @property
    def hold_needed(self) -> int:
        """The held samples a good grasp needs: the planned hold less its slack (the task's)."""
        return self.task.hold_needed

    @property
    def step_state(self):
        """The arrays the compiled step reads and writes (`episode.StepState`); the vector env
        batches them. They change in place."""
        return self.core.state

    @property
    def step_tables(self):
        """What the compiled step only reads (`episode.StepTables`)."""
        return self.core.tables

    def reference_to_action(self, phi_s, m_s) -> np.ndarray:
        """Physical references of the participating joints -> action in [-1, 1] (float32)."""
        return self.core.reference_to_action(phi_s, m_s)

    def action_to_reference(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Action (or a batch of actions along the last axis) -> (phi_s, M_s) of the
        participating joints."""
        return self.core.action_to_reference(action)

    def episode_metrics(self) -> dict:
        """The paper's criteria for the episode so far (Tables III/IV columns), and success
        (`task.criteria`)."""
        return self.core.criteria()

    def history(self) -> dict:
        """Recorded signals of the current episode as arrays (for plots and metrics)."""
        return self.core.history()

    # ----------------------------------------------------------------- state
    def get_state(self) -> dict:
        """A plain, deep-copied snapshot: plant, controller/detection, monitor, episode, RNG."""
        if not self._started:
            raise RuntimeError("call reset() before get_state()")
        return self.core.get_state() | {"rng": self.np_random.bit_generator.state}

    def set_state(self, s: dict) -> None:
        """Restore a snapshot of `get_state()`. Every entry is checked (keys, types, shapes,
        dtypes, finiteness, the object's fit, the plant's physical bounds, the record's and the
        monitor's consistency with each other and with the sample count, the env's
        configuration: `EnvCore.check_state`) before anything changes, so a bad snapshot leaves
        the env as it was. This is the unwrapped env's method: on a `gym.make` env use
        `fluidgrip_env.set_state(env, s)`, which also restores the TimeLimit's step count."""
        self.core.check_state(s, extra=("rng",))
        check_rng_state(s["rng"], type(self.np_random.bit_generator))
        self.core.set_state(s, checked=True)
        self.np_random.bit_generator.state = s["rng"]
        self._started = True

    # ----------------------------------------------------------------- render
    def render(self):
        """rgb_array: the frame (height, width, 3) uint8 (`viz.frame`: fingers, object, detected
        contacts, each finger's phase, chamber and line pressures, pump command, time); human:
        the same frame in a matplotlib window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to "
                            "gym.make('FluidGrip-v7', render_mode='rgb_array')")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human" and self._window is None and (
                why := _display_reason()) is not None:
            # refused where the first frame would be shown, not at construction, so that
            # gymnasium's check_env (which makes the env in every render mode) passes headless
            gym.logger.warn(f"{why}; no frame is shown")
            self._window = False
        if self._window is False:
            return None
        from fluidgrip_env.viz.frame import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.params, self.width, self.height)
        r = self.core.readings()
        frame = self._renderer.frame(
            r["angles"], r["object_position"], self.object.radius, r["contacts"], r["phases"],
            r["chamber_pressures"], r["line_pressure"], r["pump_command"], self.k / self.k_max)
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
        if self._window:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
        self._renderer = self._window = None

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_renderer"] = d["_window"] = None
        # views into the core's arrays: rebound
        d["_ep"] = None
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._bind_info()


def check_rng_state(state, kind) -> None:
    """ValueError naming the first bad key of a bit generator's `state` (state['rng'])."""
    probe = kind()
    ref = probe.state

    def walk(value, like, where):
        if isinstance(like, dict):
            if not isinstance(value, dict) or set(value) != set(like):
                raise ValueError(f"{where} must be a dict of the keys {sorted(like)}, got "
                                 f"{value!r:.80}")
            for key in like:
                walk(value[key], like[key], f"{where}[{key!r}]")
        elif isinstance(like, str):
            if value != like:
                raise ValueError(f"{where} must be {like!r}, got {value!r:.80}")
        elif isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{where} must be an integer >= 0, got {value!r:.80}")

    walk(state, ref, "state['rng']")
    try:
        probe.state = state
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"state['rng'] is no {kind.__name__} state: {exc}") from None


def spaces_of(core: EnvCore) -> tuple[spaces.Box, spaces.Box]:
    """The action and observation spaces of one env over `core`."""
    lo, hi = core.obs_layout.lo, core.obs_layout.hi
    return (spaces.Box(-1.0, 1.0, (core.n_action,), dtype=np.float32),
            spaces.Box(lo, hi, dtype=np.float32))


def set_state(env: gym.Env, state: dict) -> None:
    """Restore `state` (from `env.unwrapped.get_state()`) into a `gym.make` env: the unwrapped
    env's state, the TimeLimit's step count (the snapshot's sample count) and OrderEnforcing's
    reset flag. Other wrappers keep their own state (a frame stack, running statistics)."""
    from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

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
        elif isinstance(w, PassiveEnvChecker) and getattr(w, "_previous_data", 0) is None:
            # its first-step check compares against the reset's data: the restored
            # observation stands in for a reset that never ran
            w._previous_data = (u.core.observation.copy(), {})
        w = w.env


__all__ = ["DEFAULT_NOISE", "FluidGripEnv", "ObjectOverlapError", "set_state", "spaces_of"]
