"""`EnvConfig`: every option of a FluidGrip env, checked once, frozen.

`FluidGripEnv` and `FluidGripVectorEnv` build one from their keyword arguments (the env
docstring's table) and hand it down: `EnvCore(config)` makes the plan, the task and the
observation from it, and `GraspSimulation(config, grasp_torque)` the plant, the detection and
the sensing. Each option is normalised here (the sensor noise to its sigmas, the reward weights
and the random ranges to complete read-only mappings, the fingers to a tuple of names), so the
classes below read one value and never check it again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from fluidgrip_env.params import GripperParams, ObjectParams, check_integer, check_range
from fluidgrip_env.scenarios import PLANNED_OBJECT, random_ranges
from fluidgrip_env.simulation.physics import noise_of
from fluidgrip_env.task import reward_weights_of

DETECTIONS = ("model", "ideal")
INTEGRATORS = ("rk4", "radau")


def _plain(value):
    """A read-only mapping made by a config as the dict it was given (a config made again
    from another, `replace`), anything else as it is, for its check to judge."""
    return dict(value) if isinstance(value, MappingProxyType) else value


@dataclass(frozen=True)
class EnvConfig:
    """The options of the env docstring's table, each checked in one line when made.

    `scenario` stays as given: whether a fixed object is clear of the open fingers is the
    object source's check, which needs the simulation. `participating` becomes the finger names
    (all fingers for None), `sensor_noise` its sigmas (rad, Pa), `reward_weights` and
    `random_ranges` every key with its value."""

    scenario: Any = "random"
    params: GripperParams = field(default_factory=GripperParams)
    planned_object: ObjectParams = PLANNED_OBJECT
    detection: str = "model"
    participating: tuple[str, ...] | None = None
    lookahead: int = 3
    sensor_noise: Any = False
    reward_weights: Mapping[str, float] | None = None
    integrator: str = "rk4"
    detection_delay: int = 0
    detector_model_error: float = 0.0
    random_ranges: Mapping[str, tuple[float, float]] | None = None
    width: int = 480
    height: int = 480

    def __post_init__(self):
        params = GripperParams() if self.params is None else self.params
        if not isinstance(params, GripperParams):
            raise TypeError(f"params must be a GripperParams, got {type(params).__name__}")
        planned = PLANNED_OBJECT if self.planned_object is None else self.planned_object
        if not isinstance(planned, ObjectParams):
            raise TypeError(f"planned_object must be an ObjectParams, got "
                            f"{type(planned).__name__}")
        if self.detection not in DETECTIONS:
            raise ValueError(f"detection must be 'model' or 'ideal', got {self.detection!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be 'rk4' or 'radau', got {self.integrator!r}")
        names = [f.name for f in params.fingers]
        part = tuple(names) if self.participating is None else tuple(self.participating)
        bad = [f for f in part if f not in names]
        if bad or not part or len(set(part)) != len(part):
            raise ValueError(f"participating must be distinct finger names from {names}, "
                             f"got {part!r}")
        norm = {
            "params": params, "planned_object": planned, "participating": part,
            "lookahead": check_integer("lookahead", self.lookahead, 0, 20),
            "sensor_noise": noise_of(self.sensor_noise),
            "reward_weights": MappingProxyType(reward_weights_of(_plain(self.reward_weights))),
            "detection_delay": check_integer("detection_delay", self.detection_delay, 0, 10),
            "detector_model_error": check_range("detector_model_error",
                                                self.detector_model_error, -0.5, 0.5),
            "random_ranges": MappingProxyType(random_ranges(_plain(self.random_ranges))),
            "width": check_integer("width", self.width, 64, 4096),
            "height": check_integer("height", self.height, 64, 4096),
        }
        for name, value in norm.items():
            object.__setattr__(self, name, value)

    @property
    def noisy(self) -> bool:
        return self.sensor_noise[0] > 0.0 or self.sensor_noise[1] > 0.0

    def __hash__(self):
        # frozen, so hashable: the read-only mappings (and a scenario given as a mapping) by
        # their sorted items
        return hash(tuple(_hashable(getattr(self, f.name)) for f in dataclasses.fields(self)))

    def __reduce__(self):
        # pickled as its plain fields (a read-only mapping does not pickle), made again so
        return (_made, ({f.name: _plain(getattr(self, f.name))
                         for f in dataclasses.fields(self)},))

    def replace(self, **changes) -> EnvConfig:
        """This configuration with `changes`, checked again."""
        return dataclasses.replace(self, **changes)


def _hashable(value):
    if isinstance(value, Mapping):
        return tuple(sorted((k, _hashable(v)) for k, v in value.items()))
    if isinstance(value, list):
        return tuple(_hashable(v) for v in value)
    return value


def _made(fields: dict) -> EnvConfig:
    return EnvConfig(**fields)
