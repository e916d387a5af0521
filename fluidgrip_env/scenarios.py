"""Objects to grasp: the paper's Table II, the planned object, custom and random objects.

Table II is data in cm (the paper's unit, `data/paper_tables.json`); everything returned here is
SI. Nothing downstream knows a scenario number: a scenario is only an `ObjectParams`.
"""

from __future__ import annotations

import json
from dataclasses import replace
from importlib import resources

import numpy as np

from fluidgrip_env.params import ObjectParams, check_range

CM = 0.01


def paper_tables() -> dict:
    with resources.files("fluidgrip_env.data").joinpath("paper_tables.json").open() as fh:
        return json.load(fh)


_TABLES = paper_tables()
SCENARIOS: dict[int, ObjectParams] = {
    int(k): ObjectParams(radius=v["radius"] * CM,
                         position=(v["position"][0] * CM, v["position"][1] * CM))
    for k, v in _TABLES["table_II_scenarios"].items()
}
PLANNED_OBJECT = ObjectParams(radius=_TABLES["planned_object"]["radius"] * CM,
                              position=tuple(c * CM for c in _TABLES["planned_object"]["position"]))

# Ranges of `random` perturbations around the planned object (SI). Objects that would overlap a
# finger at the start are redrawn.
RANDOM_RANGES = {
    "radius": (0.010, 0.024),
    "x": (-0.005, 0.005),
    "y": (0.040, 0.055),
    "mass": (0.05, 0.2),
    "stiffness": (500.0, 2000.0),
    "static_friction": (0.3, 0.5),
}

# what a random range may span: ObjectParams' accepted ranges
RANGE_LIMITS = {"radius": (0.0, 0.1), "x": (-0.5, 0.5), "y": (-0.5, 0.5), "mass": (1e-3, 10.0),
                "stiffness": (10.0, 1e5), "static_friction": (0.0, 2.0)}


def random_ranges(overrides: dict | None) -> dict:
    """RANDOM_RANGES with `overrides` ({key: (lo, hi)}, SI), each pair finite, lo <= hi, within
    RANGE_LIMITS; ValueError naming the key otherwise."""
    out = dict(RANDOM_RANGES)
    if overrides is None:
        return out
    if not isinstance(overrides, dict):
        raise TypeError(f"random_ranges must be a dict of (lo, hi) pairs, got {overrides!r}")
    unknown = set(overrides) - set(RANDOM_RANGES)
    if unknown:
        raise ValueError(f"unknown random_ranges key(s) {sorted(unknown)}; accepted: "
                         f"{sorted(RANDOM_RANGES)}")
    for key, pair in overrides.items():
        lo_lim, hi_lim = RANGE_LIMITS[key]
        if isinstance(pair, (str, bytes)) or not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ValueError(f"random_ranges[{key!r}] must be a pair (lo, hi), got {pair!r}")
        lo = check_range(f"random_ranges[{key!r}][0]", pair[0], lo_lim, hi_lim,
                         lo_open=key == "radius")
        hi = check_range(f"random_ranges[{key!r}][1]", pair[1], lo, hi_lim)
        out[key] = (lo, hi)
    return out


OBJECT_KEYS = {"radius", "position", "mass", "stiffness", "damping", "static_friction",
               "kinetic_friction"}


def object_from_mapping(spec: dict) -> ObjectParams:
    unknown = set(spec) - OBJECT_KEYS
    if unknown:
        raise ValueError(f"unknown object key(s) {sorted(unknown)}; "
                         f"accepted: {sorted(OBJECT_KEYS)}")
    if "radius" not in spec or "position" not in spec:
        raise ValueError("an object needs at least 'radius' (m) and 'position' (x, y) in m")
    kw = dict(spec)
    kw["position"] = tuple(float(c) for c in kw["position"])
    base = ObjectParams(radius=float(kw.pop("radius")), position=kw.pop("position"))
    return replace(base, **kw)


def resolve(scenario) -> ObjectParams | str:
    """Turn a user's scenario argument into an ObjectParams, or the string 'random'."""
    if isinstance(scenario, ObjectParams):
        return scenario
    if isinstance(scenario, str):
        if scenario == "random":
            return "random"
        if scenario.isdigit():
            scenario = int(scenario)
        else:
            raise ValueError(f"scenario must be 1-6, 'random', an ObjectParams or a mapping, "
                             f"got {scenario!r}")
    if isinstance(scenario, dict):
        return object_from_mapping(scenario)
    if isinstance(scenario, (int, np.integer)) and not isinstance(scenario, bool):
        if int(scenario) not in SCENARIOS:
            raise ValueError(f"scenario must be one of {sorted(SCENARIOS)} (Table II), 'random', "
                             f"an ObjectParams or a mapping, got {scenario!r}")
        return SCENARIOS[int(scenario)]
    raise ValueError(f"scenario must be 1-6, 'random', an ObjectParams or a mapping, "
                     f"got {scenario!r}")


def random_object(rng: np.random.Generator, fits, ranges: dict = RANDOM_RANGES) -> ObjectParams:
    """Draw a perturbed object from `rng` within `ranges`; `fits(obj)` rejects objects touching a
    finger at rest."""
    r = ranges
    for _ in range(1000):
        radius = float(rng.uniform(*r["radius"]))
        position = (float(rng.uniform(*r["x"])), float(rng.uniform(*r["y"])))
        mass = float(rng.uniform(*r["mass"]))
        stiffness = float(rng.uniform(*r["stiffness"]))
        mu_s = float(rng.uniform(*r["static_friction"]))
        # mu_k follows mu_s (never above it), so every static_friction range in 0..2 is valid
        obj = ObjectParams(radius=radius, position=position, mass=mass, stiffness=stiffness,
                           static_friction=mu_s, kinetic_friction=min(0.3, 0.75 * mu_s))
        if fits(obj):
            return obj
    raise ValueError("random_ranges: no object clear of the open fingers in 1000 draws; "
                     "widen the ranges or move them away from the fingers")
