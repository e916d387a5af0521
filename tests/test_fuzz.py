"""Hypothesis fuzzing at CI size (the large run is scripts/fuzz.py, results in benchmarks/)."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.diagnostics import action_pattern, measure

objects = st.fixed_dictionaries({
    "radius": st.floats(0.008, 0.025),
    "position": st.tuples(st.floats(-0.008, 0.008), st.floats(0.035, 0.09)),
    "mass": st.floats(0.02, 1.0),
    "stiffness": st.floats(300.0, 3000.0),
})
patterns = st.sampled_from(["uniform", "bang_bang", "constant", "alternate"])


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(obj=objects, pattern=patterns, seed=st.integers(0, 2**16))
def test_extreme_actions_keep_the_plant_physical(obj, pattern, seed):
    env = FluidGripEnv(scenario=obj, sensor_noise=True)
    # a random object may touch an open finger: construction then raises (tested elsewhere)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for a in action_pattern(pattern, rng, 8, 70).astype(np.float32):
        obs, r, term, trunc, info = env.step(a)
        m = measure(env)
        assert m["finite"] and np.isfinite(r)
        assert not m["obs_clipped"] and env.observation_space.contains(obs)
        # the pump stalls at 6 bar and cavitation floors the chambers at -0.8 bar
        assert -0.8e5 - 1.0 <= m["p_min"] and m["p_max"] < 6.5e5
        # a link's axis never reaches the object's centre (penetration < radius); the 10^4-episode
        # run of scripts/fuzz.py saw at most 0.60 of the radius
        assert m["penetration_rel"] < 1.0
        assert m["fluid_error"] < 1e-14
        assert not term, info.get("failure")


def test_random_objects_that_touch_a_finger_are_refused():
    import pytest

    with pytest.raises(ValueError, match="overlaps"):
        FluidGripEnv(scenario={"radius": 0.02, "position": (0.04, 0.03)})
