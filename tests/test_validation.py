"""Bad input gives a clear error naming the parameter and the accepted range."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.params import ObjectParams


@pytest.mark.parametrize("scenario,match", [
    ({"radius": 0.0, "position": (0, 0.05)}, r"radius must be finite and in \(0"),
    ({"radius": -0.01, "position": (0, 0.05)}, r"radius"),
    ({"radius": 0.015, "position": (float("nan"), 0.05)}, r"position\[0\]"),
    ({"radius": 0.015, "position": (0, 0.05), "colour": 1}, r"unknown object key"),
    (7, r"scenario must be one of \[1, 2, 3, 4, 5, 6\]"),
    ("seven", r"scenario must be 1-6"),
    ({"radius": 0.015, "position": (0.045, 0.02)}, r"overlaps"),
])
def test_bad_scenarios(scenario, match):
    with pytest.raises(ValueError, match=match):
        FluidGripEnv(scenario=scenario)


def test_bad_reset_option():
    env = FluidGripEnv()
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"scenery": 1})
    with pytest.raises(ValueError, match="scenario must be one of"):
        env.reset(options={"scenario": 9})


def test_bad_actions():
    env = FluidGripEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
        env.step(np.zeros(7, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(8, np.nan, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf] + [0.0] * 7, np.float32))
    # finite values beyond [-1, 1] are clipped, as documented
    obs, *_ = env.step(np.full(8, 5.0, np.float32))
    assert np.array_equal(obs[env.obs_slices["previous_action"]], np.ones(8, np.float32))


@pytest.mark.parametrize("kwargs,match", [
    ({"detection": "psychic"}, "detection must be"),
    ({"lookahead": -1}, r"lookahead must be an integer in \[0, 20\]"),
    ({"sensor_noise": (0.1, -1.0)}, r"sensor_noise\[1\]"),
    ({"reward_weights": {"speed": 1.0}}, "unknown reward_weights"),
    ({"reward_weights": {"grasp": float("nan")}}, r"reward_weights\['grasp'\]"),
    ({"participating": ("pinky",)}, "participating"),
    ({"render_mode": "ascii"}, "render_mode"),
    ({"integrator": "euler"}, "integrator"),
])
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FluidGripEnv(**kwargs)


def test_object_params_validate_ranges():
    with pytest.raises(ValueError, match=r"mass must be finite and in \[0.001, 10\]"):
        ObjectParams(mass=0.0)
    with pytest.raises(ValueError, match="kinetic_friction"):
        ObjectParams(static_friction=0.2, kinetic_friction=0.3)
    with pytest.raises(TypeError, match="radius must be a real number"):
        ObjectParams(radius="big")


@pytest.mark.parametrize("build,match", [
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).ControllerParams(
        torque_tolerance=(0.001, -1.0)), r"torque_tolerance\[1\]"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).FingerParams(
        "f", (0.0, 0.0), 2), "mirror must be -1 or"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).SimParams(substeps=0),
     r"substeps must be an integer in \[1, 100000\]"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).SimParams(clear_fraction=0.0),
     r"clear_fraction must be finite and in \(0, 1\]"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).SimParams(stop_margin=-0.1),
     r"stop_margin must be finite and in \[0, 1\]"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).HydraulicParams(
        pump_flow=float("inf")), "pump_flow"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).DetectionParams(
        on_torque=(0.001, 0.001), off_torque=(0.002, 0.0005)), "off_torque < on_torque"),
])
def test_nested_parameters_are_validated(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_constructor_types_are_checked():
    with pytest.raises(TypeError, match="params must be a GripperParams"):
        FluidGripEnv(params={"fingers": 2})
    with pytest.raises(TypeError, match="planned_object must be an ObjectParams"):
        FluidGripEnv(planned_object=(0.015, 0.0, 0.0475))
    with pytest.raises(ValueError, match="detector_model_error"):
        FluidGripEnv(detector_model_error=0.9)
