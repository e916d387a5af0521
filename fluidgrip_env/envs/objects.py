"""Which object a reset grasps: one of the paper's scenarios, a custom object, or a random one."""

from __future__ import annotations

import numpy as np

from fluidgrip_env.scenarios import random_object, resolve


class ObjectSource:
    """The objects of `scenario` ("random", 1-6, an ObjectParams or a mapping; see
    `scenarios.resolve`) for a simulation (`fits`, `check_clear`): a fixed object is checked
    clear of the open fingers here, random ones are drawn within `ranges` (checked, from
    `scenarios.random_ranges`) from the caller's generator."""

    def __init__(self, scenario, ranges: dict, sim):
        self.ranges = ranges
        self._sim = sim
        self.scenario = self.resolve(scenario)
        if self.scenario == "random":
            # ranges that hold no object clear of the fingers fail here, not at the first reset
            random_object(np.random.default_rng(0), sim.fits, ranges)

    def resolve(self, scenario):
        obj = resolve(scenario)
        if obj != "random":
            self._sim.check_clear(obj)
        return obj

    def apply(self, options: dict | None) -> None:
        """A reset's `options` (only "scenario" is accepted)."""
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict such as {{'scenario': 3}} or None, got "
                            f"{options!r}")
        if options:
            unknown = set(options) - {"scenario"}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; accepted: "
                                 "['scenario']")
            if "scenario" in options:
                self.scenario = self.resolve(options["scenario"])

    def draw(self, rng):
        """The object of the next episode (random ones from `rng`)."""
        if self.scenario == "random":
            return random_object(rng, self._sim.fits, self.ranges)
        return self.scenario
