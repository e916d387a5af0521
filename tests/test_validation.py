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
        "f", (0.0, 0.0), 2), "mirror must be the integer -1 or"),
    (lambda: __import__("fluidgrip_env.params", fromlist=["x"]).SimParams(substeps=0),
     r"SimParams.substeps must be an integer in \[1, 10000\]"),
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


def _P():
    return __import__("fluidgrip_env.params", fromlist=["x"])


@pytest.mark.parametrize("build,match", [
    # each would otherwise fail later, deep in numpy, or be silently truncated
    (lambda: _P().PlanParams(torque_rise=-1.0), r"PlanParams.torque_rise must be finite"),
    (lambda: _P().PlanParams(torque_fall=float("nan")), r"PlanParams.torque_fall"),
    (lambda: _P().PlanParams(t_torque_off=100.0), r"PlanParams.t_torque_off .* \[0, 3.5\]"),
    (lambda: _P().PlanParams(coupling=(1.0, -0.6)), r"PlanParams.coupling\[1\]"),
    (lambda: _P().PlanParams(coupling="ab"), r"PlanParams.coupling must be a tuple"),
    (lambda: _P().PlanParams(duration=1e9), r"PlanParams.duration must be finite and in "
                                            r"\(0, 60\]"),
    (lambda: _P().ControllerParams(p_guard_low=float("nan")), r"p_guard_low"),
    (lambda: _P().ControllerParams(p_guard_low=1e9), r"p_guard_low .* \[-100000, 0\]"),
    (lambda: _P().ControllerParams(torque_volume=3e-6), r"torque_volume must be a tuple"),
    (lambda: _P().DetectionParams(on_torque=(float("inf"), 0.001)),
     r"DetectionParams.on_torque\[0\]"),
    (lambda: _P().DetectionParams(off_samples="2"), r"off_samples must be an integer in"),
    (lambda: _P().DetectionParams(off_samples=2.9), r"off_samples must be an integer in"),
    (lambda: _P().DetectionParams(off_samples=float("nan")), r"off_samples must be an integer"),
    (lambda: _P().SimParams(substeps=2.9), r"SimParams.substeps must be an integer"),
    (lambda: _P().SimParams(substeps=float("inf")), r"SimParams.substeps must be an integer"),
    (lambda: _P().FingerParams("f", (0.0,), 1), r"FingerParams.base must have 2 entries"),
    (lambda: _P().ObjectParams(position=("a", "b")), r"position\[0\] must be a real number"),
    (lambda: _P().ContactParams(pad_stiffness=1e12), r"ContactParams.pad_stiffness"),
    (lambda: _P().JointParams(compliance=1e-30), r"JointParams.compliance"),
])
def test_every_nested_field_is_checked_by_name(build, match):
    with pytest.raises((ValueError, TypeError), match=match) as exc:
        build()
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("argv,match", [
    (["evaluate", "--seed", "-1"], "argument --seed: must be an integer in [0, 2**63)"),
    (["train", "--algo", "ppo", "--timesteps", "8", "--out", "{tmp}/t", "--seed", "-1"],
     "argument --seed"),
    (["sweep", "--out", "{tmp}/s", "--seed", "-1"], "argument --seed"),
    (["train", "--algo", "ppo", "--timesteps", "8", "--out", "{tmp}/t", "--threads", "0"],
     "argument --threads: must be an integer in [1, 256], got 0"),
    (["train", "--algo", "ppo", "--timesteps", "8", "--out", "{tmp}/t", "--n-envs", "0"],
     "argument --n-envs: must be an integer in [1, 1024], got 0"),
    (["benchmark", "--heldout", "0"], "argument --heldout: must be an integer in [1, 100000]"),
    (["benchmark", "--heldout", "-1"], "argument --heldout"),
    (["benchmark", "--workers", "0"], "argument --workers: must be an integer in [1, 4096]"),
    (["evaluate", "--scenario", "1", "--plots", "{tmp}/file"], "--plots {tmp}/file: is a file"),
    (["sweep", "--out", "{tmp}/file", "--no-progress"], "--out {tmp}/file: is a file"),
    (["train", "--algo", "ppo", "--timesteps", "8", "--out", "{tmp}/file/x"],
     "--out {tmp}/file/x: cannot write there"),
])
def test_cli_refuses_bad_arguments_in_one_line_before_any_work(tmp_path, capsys, argv, match):
    from fluidgrip_env.baselines.cli import main

    (tmp_path / "file").write_text("")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exit
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and match.replace("{tmp}", str(tmp_path)) in err
    assert err.count("\n") == 1, err


def test_cli_output_to_a_full_disk_is_one_line():
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "fluidgrip_env.baselines.cli", "evaluate",
                               "--scenario", "2", "--policy", "petri-net"], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip() == "error: cannot write the output (No space left on device)"


def test_cli_output_into_a_closed_pipe_stops_quietly():
    import os
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first byte (`fluidgrip evaluate | head -0`)
    try:
        proc = subprocess.run([sys.executable, "-m", "fluidgrip_env.baselines.cli", "evaluate",
                               "--scenario", "2", "--policy", "petri-net"], stdout=w,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(w)
    assert proc.returncode == 141 and proc.stderr == ""


def test_the_default_task_is_a_random_object_from_adjustable_ranges():
    import gymnasium as gym

    env = gym.make("FluidGrip-v4")
    radii = []
    for seed in range(20):
        env.reset(seed=seed)
        radii.append(env.unwrapped.object.radius)
    env.reset(seed=3)
    assert env.unwrapped.object.radius == radii[3]  # the same seed, the same object
    assert len(set(radii)) == 20
    small = gym.make("FluidGrip-v4", random_ranges={"radius": (0.008, 0.012)})
    for seed in range(20):
        small.reset(seed=seed)
        assert 0.008 <= small.unwrapped.object.radius <= 0.012
    vec = gym.make_vec("FluidGrip-v4", num_envs=3, random_ranges={"radius": (0.008, 0.012)})
    vec.reset(seed=0)
    assert all(0.008 <= o.radius <= 0.012 for o in vec.row_objects)


@pytest.mark.parametrize("mu_s", [(0.25, 0.5), (0.1, 0.2), (0.0, 0.05), (1.5, 2.0)])
def test_every_friction_range_in_its_documented_limits_draws_valid_objects(mu_s):
    # mu_k is drawn as min(0.3, 0.75 mu_s), never above mu_s: no range within 0..2 can give an
    # object that a later reset (or a vector env's autoreset) refuses
    import gymnasium as gym

    env = gym.make("FluidGrip-v4", random_ranges={"static_friction": mu_s})
    for seed in range(10):
        env.reset(seed=seed)
        obj = env.unwrapped.object
        assert mu_s[0] <= obj.static_friction <= mu_s[1]
        assert obj.kinetic_friction == min(0.3, 0.75 * obj.static_friction)
    vec = gym.make_vec("FluidGrip-v4", num_envs=2, random_ranges={"static_friction": mu_s})
    vec.reset(seed=0)
    for _ in range(3):
        vec.step(vec.action_space.sample())


@pytest.mark.parametrize("ranges,match", [
    ({"colour": (0, 1)}, "unknown random_ranges key"),
    ({"radius": 0.01}, r"random_ranges\['radius'\] must be a pair"),
    ({"radius": (0.02, 0.01)}, r"random_ranges\['radius'\]\[1\] must be finite and in "
                               r"\[0.02, 0.1\]"),
    ({"mass": (0.0, 1.0)}, r"random_ranges\['mass'\]\[0\]"),
    # on the open thumb: every draw overlaps it
    ({"x": (-0.041, -0.04), "y": (0.03, 0.031), "radius": (0.02, 0.024)},
     "no object clear of the open fingers"),
])
def test_bad_random_ranges_are_refused_at_construction(ranges, match):
    with pytest.raises(ValueError, match=match):
        FluidGripEnv(random_ranges=ranges)


def test_lists_for_tuple_parameters_are_stored_as_tuples():
    # check_sequence accepts lists; the params are hashed (the plan is cached on them), so a
    # list must not reach the env as one (it raised TypeError: unhashable type in make_plan)
    from fluidgrip_env.params import DetectionParams, GripperParams, PlanParams, default_fingers
    p = GripperParams(fingers=list(default_fingers()),
                      detection=DetectionParams(on_torque=[0.003, 0.001],
                                                off_torque=[0.0015, 0.0005]),
                      plan=PlanParams(coupling=[1.0, 0.6]))
    assert isinstance(p.fingers, tuple) and isinstance(p.detection.on_torque, tuple)
    assert p == GripperParams()
    env = FluidGripEnv(scenario=1, params=p)
    env.reset(seed=0)
    assert np.isfinite(env.step(np.zeros(8, np.float32))[1])
