"""Physical, control and simulation parameters as frozen dataclasses (SI units throughout).

Every default is tagged in `docs/model.md` as sourced, assumed or derived. The numba kernels do not
read these objects: `plant.packing.pack()` turns a `GripperParams` into flat float64 arrays once
per env, whose column layout lives in `fluidgrip_env.plant.layout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

DEG = math.pi / 180.0


def check_range(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False) -> float:
    """Return `value` as float or raise ValueError naming `name` and the accepted range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {value!r}") from None
    lo_ok = v > lo if lo_open else v >= lo
    hi_ok = v < hi if hi_open else v <= hi
    if not (math.isfinite(v) and lo_ok and hi_ok):
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{name} must be finite and in {lb}{lo:g}, {hi:g}{rb}, got {value!r}")
    return v


def check_integer(name: str, value, lo: int, hi: int) -> int:
    """Return `value` as int or raise ValueError naming `name` and the accepted range; a float,
    a string or a bool is refused, never truncated."""
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
            or not lo <= int(value) <= hi):
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _check_fields(obj, ranges: dict) -> None:
    """check_range for each field: name -> (lo, hi) with lo open (a positive quantity) where
    lo is 0, else closed."""
    for n, (lo, hi) in ranges.items():
        check_range(f"{type(obj).__name__}.{n}", getattr(obj, n), lo, hi, lo_open=lo == 0.0)


def check_sequence(name: str, value, lo: float, hi: float, *, lo_open: bool = False,
                   length: int | None = None) -> None:
    """A tuple or list of real numbers, each in [lo, hi] (lo open if asked), of `length`."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise TypeError(f"{name} must be a tuple of numbers, got {value!r}")
    if length is not None and len(value) != length:
        raise ValueError(f"{name} must have {length} entries, got {len(value)}")
    if len(value) == 0:
        raise ValueError(f"{name} must not be empty")
    for i, v in enumerate(value):
        check_range(f"{name}[{i}]", v, lo, hi, lo_open=lo_open)


def freeze_sequences(obj) -> None:
    """Store every list-valued field of the frozen dataclass `obj` as a tuple: the params are
    hashed (the plan is cached on them), and a list, accepted by check_sequence, is not."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, list):
            object.__setattr__(obj, f.name, tuple(value))


@dataclass(frozen=True)
class JointParams:
    """One finger joint with its flexible fluidic actuator and the link distal to it."""

    link_length: float = 0.035          # m
    link_mass: float = 0.015            # kg, COM at mid-link
    displacement: float = 1.0e-6        # a0: chamber volume per radian at phi = 0, m^3/rad
    displacement_taper: float = 0.3     # c_a: a(phi) falls by this fraction over the stroke
    stroke: float = math.pi / 2         # phi_span, rad (upper joint stop)
    dead_volume: float = 3.0e-7         # V0, m^3
    compliance: float = 1.0e-12         # C_A, chamber wall + fluid, m^3/Pa
    return_torque: float = 0.01         # tau0 of the elastic return, N m
    return_stiffness: float = 0.10      # k_E, N m/rad
    damping: float = 2.0e-3             # D, N m s/rad
    hold_torque: float = 0.004          # M_hold (Table I, phase 2): above M_off, ~0.07 N, N m
    release_torque: float = -0.010      # M_release (Table I, phases 4-5), N m

    def __post_init__(self):
        # physical ranges of a finger joint a few cm long
        _check_fields(self, {"link_length": (0.0, 0.2), "link_mass": (1e-4, 1.0),
                             "displacement": (0.0, 1e-4), "stroke": (0.0, math.pi),
                             "dead_volume": (0.0, 1e-4), "compliance": (1e-15, 1e-9),
                             "return_stiffness": (0.0, 10.0), "damping": (0.0, 1.0),
                             "hold_torque": (0.0, 1.0)})
        check_range("JointParams.displacement_taper", self.displacement_taper, 0.0, 0.9)
        check_range("JointParams.return_torque", self.return_torque, 0.0, 1.0)
        check_range("JointParams.release_torque", self.release_torque, -1.0, 0.0, hi_open=True)

    def area(self, phi: float) -> float:
        """Displacement a(phi) = dV_g/dphi; the actuator torque is p * a(phi) by virtual work."""
        return self.displacement * (1.0 - self.displacement_taper * phi / self.stroke)


DISTAL = JointParams(link_length=0.025, link_mass=0.010, displacement=0.5e-6, compliance=5.0e-13,
                     return_torque=0.004, return_stiffness=0.04, damping=5.0e-4,
                     hold_torque=0.0015, release_torque=-0.004)


@dataclass(frozen=True)
class FingerParams:
    """A planar finger: base in the world frame (WKS), mirror sign and open splay."""

    name: str
    base: tuple[float, float]           # m, WKS
    mirror: int                         # +1 bends towards -x (forefinger), -1 towards +x (thumb)
    splay: float = 20.0 * DEG           # outward angle of the open finger, rad
    joints: tuple[JointParams, ...] = (JointParams(), DISTAL)

    def __post_init__(self):
        freeze_sequences(self)
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"FingerParams.name must be a non-empty string, got {self.name!r}")
        if isinstance(self.mirror, bool) or self.mirror not in (-1, 1) or not isinstance(
                self.mirror, (int, np.integer)):
            raise ValueError(f"FingerParams.mirror must be the integer -1 or +1, got "
                             f"{self.mirror!r}")
        if (not isinstance(self.joints, (tuple, list)) or len(self.joints) < 1
                or not all(isinstance(j, JointParams) for j in self.joints)):
            raise ValueError("FingerParams.joints must be a non-empty tuple of JointParams")
        check_sequence("FingerParams.base", self.base, -1.0, 1.0, length=2)
        check_range("FingerParams.splay", self.splay, -math.pi / 2, math.pi / 2)


@dataclass(frozen=True)
class HydraulicParams:
    """Pump, pump line and valves (water)."""

    density: float = 1000.0             # kg/m^3
    discharge_coefficient: float = 0.6
    orifice_diameter: float = 0.5e-3    # m
    p_cr: float = 5.0e3                 # Pa, regularisation of the square-root orifice law
    pump_flow: float = 4.8e-6           # Q_max, m^3/s at full pulse width
    pump_slip: float = 8.0e-12          # G_P, m^3/(s Pa): internal leakage, stall at Q_max/G_P
    pump_lag: float = 0.01              # tau_m, s
    valve_time: float = 3.0e-3          # opening/closing time of the on/off valves, s
    p_min: float = -0.8e5               # Pa gauge: cavitation floor
    line_compliance: float = 5.0e-14    # C_L, m^3/Pa: documented; the line is quasi-static

    def __post_init__(self):
        _check_fields(self, {"density": (100.0, 2e4), "discharge_coefficient": (0.0, 1.0),
                             "orifice_diameter": (0.0, 0.01), "p_cr": (0.0, 1e6),
                             "pump_flow": (0.0, 1e-3), "pump_slip": (0.0, 1e-6),
                             "pump_lag": (1e-4, 10.0), "valve_time": (0.0, 0.1),
                             "line_compliance": (0.0, 1e-9)})
        check_range("HydraulicParams.p_min", self.p_min, -1.0e5, 0.0, hi_open=True)

    @property
    def valve_conductance(self) -> float:
        """K_v = C_d A sqrt(2/rho), m^3/(s Pa^0.5)."""
        area = math.pi * (0.5 * self.orifice_diameter) ** 2
        return self.discharge_coefficient * area * math.sqrt(2.0 / self.density)


@dataclass(frozen=True)
class ContactParams:
    """Finger pads, joint stops and the table."""

    pad_radius: float = 0.005           # r_f, capsule radius of the links, m
    pad_friction: float = 0.8           # mu_c finger pad on object
    pad_stiffness: float = 1000.0       # k_t of the Dahl pad-friction element, N/m
    pad_damping: float = 0.5            # c_t, N s/m
    pad_force_floor: float = 0.05       # N: keeps the Dahl rate finite at vanishing normal force
    pad_relax_time: float = 2.0e-3      # s: the pad element relaxes once contact opens
    stop_stiffness: float = 1.0         # N m/rad
    stop_damping: float = 1.0e-3        # N m s/rad
    gravity: float = 9.81               # m/s^2, normal to the table plane
    stick_velocity: float = 5.0e-3      # Karnopp band, m/s
    stick_time: float = 5.0e-3          # s: a stuck object's residual velocity decays this fast

    def __post_init__(self):
        _check_fields(self, {"pad_radius": (0.0, 0.05), "pad_friction": (0.0, 5.0),
                             "pad_stiffness": (0.0, 1e6), "pad_damping": (0.0, 100.0),
                             "pad_force_floor": (0.0, 10.0), "pad_relax_time": (1e-5, 1.0),
                             "stop_stiffness": (0.0, 1e3), "stop_damping": (0.0, 10.0),
                             "gravity": (0.0, 100.0), "stick_velocity": (1e-5, 1.0),
                             "stick_time": (1e-5, 1.0)})


@dataclass(frozen=True)
class ObjectParams:
    """The deformable cylinder: what the controller does not know."""

    radius: float = 0.015               # m
    position: tuple[float, float] = (0.0, 0.0475)  # m, WKS
    mass: float = 0.10                  # kg
    stiffness: float = 1000.0           # k_r, radial spring constant, N/m
    damping: float = 0.5                # c_r, N s/m
    static_friction: float = 0.4        # mu_s on the table
    kinetic_friction: float = 0.3       # mu_k on the table

    def __post_init__(self):
        freeze_sequences(self)
        check_range("radius", self.radius, 0.0, 0.1, lo_open=True)
        check_sequence("position", self.position, -0.5, 0.5, length=2)
        check_range("mass", self.mass, 1e-3, 10.0)
        check_range("stiffness", self.stiffness, 10.0, 1e5)
        check_range("damping", self.damping, 0.0, 50.0)
        check_range("static_friction", self.static_friction, 0.0, 2.0)
        check_range("kinetic_friction", self.kinetic_friction, 0.0, self.static_friction)


@dataclass(frozen=True)
class ControllerParams:
    """Hybrid position/torque joint controllers and the nonlinear PI pump controller."""

    angle_tolerance: float = 1.0 * DEG  # e_phi: normalised demand 1 at this angle error
    # torque tolerance max(e_M, rel * |M_target|): absolute part below the detection's M_off so a
    # zero torque reference releases the contact; relative part calms the loop while holding
    torque_tolerance: tuple[float, ...] = (0.0012, 0.0004)  # e_M per joint position in finger
    torque_tolerance_rel: float = 0.15
    # Volume per N m of torque change at a blocked joint: C_A/a + a/(k_r r^2) at the planned
    # contact with the nominal object (derived in docs/model.md), per joint position in finger.
    torque_volume: tuple[float, ...] = (1.5e-6, 3.1e-6)
    # Compliance of the hybrid scheme: in torque mode the reference torque falls by M_grasp for
    # every `torque_overshoot` the joint closes beyond its angle reference, so a finger with two
    # torque-controlled joints on one frictional contact cannot roll the object away.
    torque_overshoot: float = 20.0 * DEG
    torque_deadband: float = 0.0 * DEG  # overshoot tolerated before the compliance acts
    # where the joint lags phi_s the compliance raises the torque too, by at most this fraction
    # of M_s (0 turns the raise off)
    compliance_raise: float = 1.0
    keep_open: float = 0.5              # an open valve stays in the group down to this demand
    torque_weight: float = 2.0          # vote weight of torque-controlled joints
    reverse_ratio: float = 2.0          # opposite demand must be this much larger to reverse
    flow_gain: float = 0.6              # torque mode: fraction of the volume error per sample
    # position mode: its own gain and keep-open level (>= 1: no hysteresis); above 1 the loop
    # pulses and over-corrects (docs/calibration.md, appendix §2: tried, not adopted)
    position_flow_gain: float = 0.6
    position_keep_open: float = 0.5
    # hybrid force limit: a position-controlled joint whose finger is in (detected) contact
    # presses with at most this multiple of its M_grasp (0: no limit)
    position_torque_limit: float = 1.0
    integral_gain: float = 0.3          # K_I on the normalised demand, 1/s
    # position mode: the demand grows by this gain times the integral of the normalised angle
    # error inside the tolerance since the joint's valve last opened (1/s), so what the dead band
    # leaves is closed in the end (0: a pure dead band)
    position_integral_gain: float = 0.0
    p_guard_low: float = -0.6e5         # Pa: never ask the line for less while draining
    # pulse width modulation of the on/off valves: the shortest pulse a valve makes, as a
    # fraction of the sample. 1: an open valve stays open for the whole sample; below 1 each open
    # valve's duty is sized to its own joint's volume at the line pressure that the most
    # demanding one needs fully open, and is at least this (and the valve's switching time)
    valve_min_duty: float = 1.0
    # the position loop of a finger without detected contact (free motion): its own angle
    # tolerance and flow gain; None: the ones above, as in contact. Free, the volume model (stroke
    # and chamber compression) is what the joint takes; in contact the object's reaction needs
    # more volume per degree, which a flow gain above 1 gives (docs/calibration.md, appendix §2)
    free_angle_tolerance: float | None = None
    free_flow_gain: float | None = None
    # the posture hold (PlanParams.hold "posture") made bumpless and one-sided: its target is
    # phi_s plus the offset of the measured angle from phi_s at the finger's first detected
    # contact (no jump at the transfer), and while the finger presses the loop only fills, so
    # it never pulls the finger off the object; False: the target is phi_s, both ways
    bumpless_hold: bool = False
    # an explicit release: a torque reference within this fraction of the joint's M_grasp
    # counts as zero (a small offset neither presses nor blocks the release); 0: exact zero only
    release_band: float = 0.0

    def __post_init__(self):
        freeze_sequences(self)
        if not isinstance(self.bumpless_hold, (bool, np.bool_)):
            raise ValueError(f"ControllerParams.bumpless_hold must be True or False, got "
                             f"{self.bumpless_hold!r}")
        # below the smallest hold torque of Table I (M_hold ~0.08 M_grasp), which must press
        check_range("ControllerParams.release_band", self.release_band, 0.0, 0.3)
        check_range("ControllerParams.torque_deadband", self.torque_deadband, 0.0, 1.0)
        check_range("ControllerParams.compliance_raise", self.compliance_raise, 0.0, 10.0)
        _check_fields(self, {"angle_tolerance": (0.0, 1.0), "torque_overshoot": (0.0, math.pi),
                             "keep_open": (0.0, 10.0), "torque_weight": (0.0, 100.0),
                             "reverse_ratio": (0.0, 100.0), "flow_gain": (0.0, 10.0),
                             "position_flow_gain": (0.0, 10.0),
                             "position_keep_open": (0.0, 10.0)})
        check_range("ControllerParams.position_torque_limit", self.position_torque_limit,
                    0.0, 100.0)
        check_range("ControllerParams.integral_gain", self.integral_gain, 0.0, 100.0)
        check_range("ControllerParams.position_integral_gain", self.position_integral_gain, 0.0,
                    100.0)
        for name in ("torque_tolerance", "torque_volume"):
            check_sequence(f"ControllerParams.{name}", getattr(self, name), 0.0, 1.0,
                           lo_open=True)
        check_range("ControllerParams.torque_tolerance_rel", self.torque_tolerance_rel, 0.0, 1.0)
        check_range("ControllerParams.p_guard_low", self.p_guard_low, -1.0e5, 0.0)
        check_range("ControllerParams.valve_min_duty", self.valve_min_duty, 0.0, 1.0)
        if self.free_angle_tolerance is not None:
            check_range("ControllerParams.free_angle_tolerance", self.free_angle_tolerance,
                        0.0, 1.0, lo_open=True)
        if self.free_flow_gain is not None:
            check_range("ControllerParams.free_flow_gain", self.free_flow_gain, 0.0, 10.0,
                        lo_open=True)


@dataclass(frozen=True)
class DetectionParams:
    """Model-based contact detection from y, u, w (no contact sensors)."""

    # about twice the largest positive free-motion error of M_hat (1.4 / 0.26 mN m, measured in
    # docs/calibration.md, appendix §3), so free motion never reads as contact
    on_torque: tuple[float, ...] = (0.003, 0.001)    # M_on per joint position in finger, N m
    off_torque: tuple[float, ...] = (0.0015, 0.0005)  # M_off, N m
    off_samples: int = 2                # consecutive samples below M_off before contact is off
    # the detection knows u and w: while a joint's valve is open the chamber pressure follows
    # the pump line, not the contact, so a sample with the valve open while the joint's torque
    # reference presses (M_s > 0) does not count towards losing contact
    blank_open_valve: bool = False

    def __post_init__(self):
        freeze_sequences(self)
        if not isinstance(self.blank_open_valve, (bool, np.bool_)):
            raise ValueError(f"DetectionParams.blank_open_valve must be True or False, got "
                             f"{self.blank_open_valve!r}")
        check_sequence("DetectionParams.on_torque", self.on_torque, 0.0, 1.0, lo_open=True)
        check_sequence("DetectionParams.off_torque", self.off_torque, 0.0, 1.0, lo_open=True)
        if len(self.on_torque) != len(self.off_torque):
            raise ValueError("DetectionParams.on_torque and off_torque need one value per joint "
                             f"position each, got {len(self.on_torque)} and "
                             f"{len(self.off_torque)}")
        for on, off in zip(self.on_torque, self.off_torque, strict=True):
            if not 0.0 < off < on:
                raise ValueError("DetectionParams needs 0 < off_torque < on_torque per joint, "
                                 f"got on={self.on_torque}, off={self.off_torque}")
        check_integer("DetectionParams.off_samples", self.off_samples, 1, 100)


HOLDS = ("torque", "posture")  # PlanParams.hold


@dataclass(frozen=True)
class PlanParams:
    """The superior level's planned ramps (same shape for every finger)."""

    duration: float = 3.5               # s
    t_close: float = 0.25               # closing starts
    t_fast_end: float = 0.75            # end of the fast closing segment
    x_fast: float = 0.6                 # closing fraction reached at t_fast_end
    t_closed: float = 1.75              # fully closed (fraction 1)
    t_open: float = 2.50                # opening starts (k_PDE)
    t_opened: float = 3.25              # fully open again
    x_contact: float = 0.8              # planned contact at this closing fraction
    coupling: tuple[float, ...] = (1.0, 0.6)  # joint angle ratios along the closing path
    grasp_force: float = 0.9            # N: planned normal force per finger
    torque_rise: float = 0.30           # s from planned contact to the grasp torque
    t_torque_off: float = 2.25          # torque ramp down starts
    torque_fall: float = 0.20           # s
    # per joint position in finger, what the joint holds in contact (phases 2-4, and the plan's
    # grasp): "torque" switches it to torque control, "posture" keeps it in position control
    # under the force limit of hybrid control (ControllerParams.position_torque_limit);
    # None: every joint holds a torque
    hold: tuple[str, ...] | None = None

    def __post_init__(self):
        freeze_sequences(self)
        if self.hold is not None and (
                isinstance(self.hold, (str, bytes)) or not isinstance(self.hold, (tuple, list))
                or not self.hold or any(h not in HOLDS for h in self.hold)):
            raise ValueError(f"PlanParams.hold must be a non-empty tuple of {' or '.join(HOLDS)}"
                             f" per joint position in finger, got {self.hold!r}")
        if self.hold is not None and "torque" not in self.hold:
            raise ValueError(f"PlanParams.hold needs a 'torque' joint to grasp with, got "
                             f"{self.hold!r}")
        check_range("PlanParams.duration", self.duration, 0.0, 60.0, lo_open=True)
        for name in ("t_close", "t_fast_end", "t_closed", "t_open", "t_opened", "t_torque_off"):
            check_range(f"PlanParams.{name}", getattr(self, name), 0.0, self.duration)
        for name in ("torque_rise", "torque_fall"):
            check_range(f"PlanParams.{name}", getattr(self, name), 0.0, self.duration,
                        lo_open=True)
        check_sequence("PlanParams.coupling", self.coupling, 0.0, 10.0, lo_open=True)
        ts = [self.t_close, self.t_fast_end, self.t_closed, self.t_open, self.t_opened]
        if not (0.0 <= ts[0] < ts[1] < ts[2] < ts[3] < ts[4] <= self.duration):
            raise ValueError("PlanParams times must satisfy 0 <= t_close < t_fast_end < t_closed "
                             f"< t_open < t_opened <= duration, got {ts} and {self.duration}")
        check_range("PlanParams.grasp_force", self.grasp_force, 0.0, 20.0, lo_open=True)
        check_range("PlanParams.x_fast", self.x_fast, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range("PlanParams.x_contact", self.x_contact, self.x_fast, 1.0, lo_open=True,
                    hi_open=True)


@dataclass(frozen=True)
class MetricParams:
    """Q_e (eqs. 18-20): the guard of the relative angle deviation where the reference angle
    is ~0, and the one weighting factor K_R of the torque deviations (eq. 19)."""

    angle_guard: float = 5.0 * DEG      # denominator max(|phi_s|, angle_guard), rad
    # K_R, 1/(N m); None: 1 / (2 max M_grasp), the torque range the references span
    # (docs/calibration.md, appendix §4)
    torque_weight: float | None = None
    # success (docs/calibration.md, appendix §4): each participating finger's true torque sum within
    # this fraction of its planned grasp torque for the planned hold, and the object moved by
    # at most `move_bound`
    hold_tolerance: float = 0.35
    move_bound: float = 0.015           # m
    # the planned hold may be missed by this much time (s): round(hold_slack / t_a) samples of
    # slack, so that a grasp is not judged at the resolution of one sample
    hold_slack: float = 0.0

    def __post_init__(self):
        check_range("MetricParams.angle_guard", self.angle_guard, 0.0, 1.0, lo_open=True)
        check_range("MetricParams.hold_slack", self.hold_slack, 0.0, 1.0)
        check_range("MetricParams.hold_tolerance", self.hold_tolerance, 0.0, 1.0, lo_open=True)
        check_range("MetricParams.move_bound", self.move_bound, 0.0, 0.5, lo_open=True)
        if self.torque_weight is not None:
            check_range("MetricParams.torque_weight", self.torque_weight, 0.0, 1e6,
                        lo_open=True)

    def k_r(self, grasp_torque) -> float:
        """K_R for a plan with these grasp torques M_grasp (N,)."""
        if self.torque_weight is not None:
            return float(self.torque_weight)
        return 1.0 / (2.0 * float(np.max(grasp_torque)))


@dataclass(frozen=True)
class SimParams:
    """Sampling and integration.

    Off the joint stops the plant's stiffest mode is ~1.6x slower than on them (docs/model.md
    §5), so a sample that starts with every joint at least `stop_margin` clear of its
    stops is integrated in `clear_fraction * substeps` steps; it is integrated again with
    `substeps` if a joint reaches a stop on the way.
    """

    sample_time: float = 0.05           # t_a, s
    substeps: int = 32                  # RK4 steps per sample: h ~ 1.56 ms (docs/model.md)
    clear_fraction: float = 0.71875     # of substeps, clear of the stops: 23 steps, 2 of 1.5 ms
    #                                     on the valve ramp, then 21 of 2.24 ms
    stop_margin: float = 0.05           # rad, clearance from the stops for the longer step
    # a sample whose valve commands are held and whose rates move no state by more than this
    # fraction of the Radau reference's absolute tolerance (layout.ATOL_*) is a rest: the state
    # is kept, not integrated (closed_loop_sample); 0 integrates every sample
    rest_fraction: float = 1e-3
    # A stiff, strongly damped or light object speeds up the contact mode: a sample takes the
    # least multiple of `substeps` that keeps h * lambda <= step_limit, lambda = c/m + sqrt(k/m)
    # of the contact (docs/calibration.md, appendix §5). RK4 is stable to 2.79 on the real axis.
    step_limit: float = 2.5
    # Bounds far beyond any converged run (the fuzz over the full accepted ranges,
    # benchmarks/fuzz.md): past one the state has diverged, the sample is rolled back and the
    # episode terminates (docs/calibration.md, appendix §5).
    pressure_bound: float = 6.0e6       # Pa, 10x the pump's stall pressure Q_max / G_P
    joint_speed_bound: float = 100.0    # rad/s, ~10x what an open valve at stall drives
    object_speed_bound: float = 5.0     # m/s
    # a pad deeper in the object than this fraction of its radius has crushed it past its axis,
    # where the disc contact model has no meaning
    penetration_bound: float = 1.0

    def __post_init__(self):
        check_range("SimParams.sample_time", self.sample_time, 0.005, 0.2)
        check_integer("SimParams.substeps", self.substeps, 1, 10000)
        check_range("SimParams.clear_fraction", self.clear_fraction, 0.0, 1.0, lo_open=True)
        check_range("SimParams.stop_margin", self.stop_margin, 0.0, 1.0)
        check_range("SimParams.rest_fraction", self.rest_fraction, 0.0, 1.0)
        check_range("SimParams.step_limit", self.step_limit, 0.1, 2.79)
        check_range("SimParams.pressure_bound", self.pressure_bound, 1e5, 1e9)
        check_range("SimParams.joint_speed_bound", self.joint_speed_bound, 1.0, 1e6)
        check_range("SimParams.object_speed_bound", self.object_speed_bound, 0.01, 1e4)
        check_range("SimParams.penetration_bound", self.penetration_bound, 0.01, 10.0)

    @property
    def step(self) -> float:
        return self.sample_time / int(self.substeps)

    @property
    def substeps_clear(self) -> int:
        """RK4 steps of a sample that starts clear of the stops."""
        return max(1, round(int(self.substeps) * self.clear_fraction))


def default_fingers() -> tuple[FingerParams, ...]:
    """Thumb and forefinger as mirror images 6 cm apart (docs/model.md, geometry)."""
    return (FingerParams("thumb", (-0.03, 0.0), -1), FingerParams("forefinger", (0.03, 0.0), 1))


# the highest stall pressure Q_max / G_P accepted (GripperParams): 10x the default pump's
# 6e5 Pa, the range where the fixed RK4 step was checked to converge
STALL_LIMIT = 6.0e6


@dataclass(frozen=True)
class GripperParams:
    fingers: tuple[FingerParams, ...] = field(default_factory=default_fingers)
    hydraulics: HydraulicParams = field(default_factory=HydraulicParams)
    contact: ContactParams = field(default_factory=ContactParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    detection: DetectionParams = field(default_factory=DetectionParams)
    plan: PlanParams = field(default_factory=PlanParams)
    metrics: MetricParams = field(default_factory=MetricParams)
    sim: SimParams = field(default_factory=SimParams)

    def __post_init__(self):
        freeze_sequences(self)
        if len(self.fingers) < 1 or not all(isinstance(f, FingerParams) for f in self.fingers):
            raise ValueError("GripperParams.fingers must be a non-empty tuple of FingerParams")
        names = [f.name for f in self.fingers]
        if len(set(names)) != len(names):
            raise ValueError(f"GripperParams.fingers need distinct names, got {names}")
        mmax = max(len(f.joints) for f in self.fingers)
        for name, seq in (("ControllerParams.torque_tolerance", self.controller.torque_tolerance),
                          ("ControllerParams.torque_volume", self.controller.torque_volume),
                          ("DetectionParams.on_torque", self.detection.on_torque),
                          ("DetectionParams.off_torque", self.detection.off_torque),
                          ("PlanParams.coupling", self.plan.coupling),
                          ("PlanParams.hold", self.plan.hold or ("torque",) * mmax)):
            if len(seq) < mmax:
                raise ValueError(f"{name} needs one value per joint position in a finger "
                                 f"({mmax}), got {len(seq)}")
        # a pump that stalls far past STALL_LIMIT makes the line too stiff for the fixed RK4
        # step, and its results would move with the substeps unflagged
        stall = self.hydraulics.pump_flow / self.hydraulics.pump_slip
        if stall > STALL_LIMIT:
            raise ValueError(f"HydraulicParams.pump_flow / pump_slip, the pump's stall pressure, "
                             f"must be at most {STALL_LIMIT:g} Pa, got {stall:.3g} Pa")

    @property
    def n_joints(self) -> int:
        return sum(len(f.joints) for f in self.fingers)

    def joints(self) -> list[JointParams]:
        return [j for f in self.fingers for j in f.joints]
