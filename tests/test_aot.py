"""The entry points compiled ahead of time (fluidgrip_env/compiled/aot.py) against numba's JIT."""

import pickle
from pathlib import Path

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.compiled import aot
from fluidgrip_env.envs import encoding as enc
from fluidgrip_env.envs import episode as E

CONFIGS = [
    {"scenario": "random"},
    {"scenario": "random", "sensor_noise": True, "detection_delay": 2},
    {"scenario": "random", "participating": ("thumb",), "detection": "ideal"},
    {"scenario": 3},
]


# these compare the compiled module with the JIT; FLUIDGRIP_JIT=1 switches the module off
needs_aot = pytest.mark.skipif(not aot.ENABLED, reason="FLUIDGRIP_JIT asks for the JIT only")


def _module():
    mod = aot.compiled_module()
    assert mod is not None, ("fluidgrip_env._kernels is missing or was built from other kernel "
                             "sources: run scripts/install.sh or "
                             "python -m fluidgrip_env.compiled.build")
    return mod


@needs_aot
def test_an_installed_env_steps_with_the_compiled_module():
    mod = _module()
    env = FluidGripEnv()
    env.reset(seed=0)
    assert env.core._step_fn is mod.step_sample and env.core._clip_fn is mod.clip_action
    assert env.core._observe_fn is mod.observe
    # the compiled functions cannot be pickled: a copy picks them again
    copy = pickle.loads(pickle.dumps(env))
    assert copy.core._step_fn is mod.step_sample and copy.monitor._advance is mod.advance


def _episodes(env, seed, episodes=2):
    """Everything the env hands out over whole episodes with actions also outside [-1, 1]."""
    rng = np.random.default_rng(seed)
    out = []
    env.reset(seed=seed)
    for _ in range(episodes):
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(rng.uniform(-1.2, 1.2, env.action_space.shape))
            done = term or env.k >= env.k_max
            out.append((obs, r, term, info))
        out.append(env.history())
        env.reset()
    return out


@needs_aot
@pytest.mark.parametrize("kwargs", CONFIGS)
def test_compiled_module_and_jit_give_the_same_episodes_bit_for_bit(kwargs, monkeypatch,
                                                                  bitwise_equal):
    """The same source, numba, LLVM, options and CPU: the same machine code, so every value is
    the same, not merely close."""
    _module()
    ahead = FluidGripEnv(**kwargs)
    got = _episodes(ahead, seed=11)
    assert ahead.core._step_fn is not E.step_sample
    monkeypatch.setattr(aot, "ENABLED", False)
    jit = FluidGripEnv(**kwargs)
    want = _episodes(jit, seed=11)
    assert jit.core._step_fn is E.step_sample and jit.core._clip_fn is enc.clip_action
    assert len(got) == len(want) and bitwise_equal(got, want)


@needs_aot
@pytest.mark.parametrize("scenario", [5, 6])
def test_the_petri_net_policy_runs_the_same_with_the_compiled_monitor(scenario, monkeypatch,
                                                                    bitwise_equal):
    """GraspPetriNet.step fires through the compiled `advance`; the scripted policy's episodes
    (scenarios 5 and 6 pass through phase 2) must be the JIT's exactly."""
    from fluidgrip_env.policies import PetriNetCoordination

    mod = _module()

    def episode():
        env = FluidGripEnv(scenario=scenario)
        policy = PetriNetCoordination(env)
        obs, _ = env.reset(seed=0)
        out, done, start = [], False, True
        while not done:
            a, _ = policy.predict(obs, episode_start=np.array([start]))
            obs, r, term, trunc, info = env.step(a)
            out.append((a, obs, r, policy.phases()))
            done, start = term or env.k >= env.k_max, False
        return out, policy._states[0][0]._advance

    got, fn = episode()
    assert fn is mod.advance
    monkeypatch.setattr(aot, "ENABLED", False)
    want, fn = episode()
    assert fn is not mod.advance
    assert bitwise_equal(got, want)


@needs_aot
def test_arguments_of_another_type_get_the_jit():
    """The compiled code reads its arguments as the types it was built for; anything else must
    go to the JIT (a float32 action would otherwise be read as float64: garbage or a crash)."""
    mod = _module()
    good = (np.zeros(4),)
    assert aot.pick("clip_action", enc.clip_action, good) is mod.clip_action
    for bad in [(np.zeros(4, np.float32),), (np.zeros(8)[::2],), (np.zeros((2, 2)),),
                (np.zeros(4, np.int64),), ([0.0] * 4,)]:
        assert aot.pick("clip_action", enc.clip_action, bad) is enc.clip_action, bad
    ro = np.zeros(4)
    ro.flags.writeable = False
    assert aot.pick("clip_action", enc.clip_action, (ro,)) is enc.clip_action


@needs_aot
def test_a_module_built_from_other_sources_is_not_used(monkeypatch):
    _module()
    monkeypatch.setattr(aot, "_loaded", {"digest": "0" * 40})  # as if a kernel were edited
    with pytest.warns(UserWarning, match="other kernel sources"):
        assert aot.pick("clip_action", enc.clip_action, (np.zeros(4),)) is enc.clip_action
    assert aot.compiled_module() is None


@needs_aot
def test_a_module_built_for_another_cpu_is_not_used(monkeypatch):
    """It holds the build host's instructions (target_cpu="host"): elsewhere they may not exist."""
    _module()
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "host_cpu", lambda: "some-other-cpu:+avx2")
    with pytest.warns(UserWarning, match="another CPU"):
        assert aot.compiled_module() is None


@needs_aot
def test_the_diagnostics_unclipped_observation_takes_the_jit():
    """`_encode(-inf, inf)` passes floats where the export takes arrays."""
    mod = _module()
    env = FluidGripEnv()
    env.reset(seed=0)
    args = env.core._observe_args(-np.inf, np.inf, np.empty(env.obs_layout.lo.shape, np.float32))
    assert aot.pick("observe", E.observe, args) is E.observe
    assert aot.pick("observe", E.observe, env.core.kernel_calls()["observe"]) is mod.observe


def test_install_script_installs_the_build_requirements_first():
    """scripts/install.sh builds without isolation, so it must install exactly the
    [build-system] requires of pyproject.toml first, or the build would miss numba and leave
    the env on the JIT."""
    import re
    from pathlib import Path

    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

    root = Path(__file__).resolve().parent.parent
    requires = tomllib.loads((root / "pyproject.toml").read_text())["build-system"]["requires"]
    script = (root / "scripts" / "install.sh").read_text()
    listed = re.search(r"BUILD_REQUIRES=\(([^)]*)\)", script).group(1)
    assert re.findall(r'"([^"]+)"', listed) == requires
    assert "--no-build-isolation" in script


def test_a_numba_without_pycc_gives_a_clear_message(monkeypatch):
    # numba.pycc is pending deprecation: without it the build stops with a message that says
    # the JIT remains, before anything is compiled
    import sys

    from fluidgrip_env.compiled import build

    monkeypatch.setitem(sys.modules, "numba.pycc", None)  # import numba.pycc raises ImportError
    with pytest.raises(RuntimeError, match="has no numba.pycc .* runs on numba's JIT"):
        build.compile_module(Path("/nonexistent/_kernels.so"), "")


def test_the_env_runs_on_the_jit_where_the_compiled_module_is_missing(monkeypatch):
    monkeypatch.setattr(aot, "_loaded", {"module": None})  # as if the build had failed
    env = FluidGripEnv(scenario=2)
    env.reset(seed=0)
    assert env.core._step_fn is E.step_sample
    obs, *_ = env.step(env.action_space.sample())
    assert np.isfinite(obs).all()


def test_the_build_children_import_this_source_tree():
    # the build's children import fluidgrip_env from the tree being built (not from whatever
    # install happens to be on the path; on a fresh machine there is none)
    from fluidgrip_env.compiled import build

    first = build._child_env()["PYTHONPATH"].split(":")[0]
    assert (Path(first) / "fluidgrip_env" / "compiled" / "build.py").samefile(build.__file__)


def test_an_install_whose_kernels_fail_to_build_goes_on_without_them(monkeypatch, tmp_path):
    # setup.py's build_ext: a failed compile warns and leaves no output to copy, so that pip
    # installs the package (which then runs on the JIT) instead of failing
    import runpy

    import setuptools
    from setuptools.dist import Distribution

    from fluidgrip_env.compiled import build

    monkeypatch.setattr(setuptools, "setup", lambda **kw: None)
    ns = runpy.run_path(str(Path(__file__).resolve().parents[1] / "setup.py"))

    def fail(output):
        raise RuntimeError("no compiler")

    monkeypatch.setattr(build, "build", fail)
    dist = Distribution({"name": "x", "ext_modules": [setuptools.Extension("x._k", sources=[])]})
    cmd = ns["BuildKernels"](dist)
    cmd.build_lib, cmd.build_temp = str(tmp_path), str(tmp_path)
    cmd.ensure_finalized()
    warned = []
    monkeypatch.setattr(cmd, "warn", warned.append)
    cmd.build_extensions()
    assert cmd.extensions == [] and cmd.get_outputs() == []
    assert "were not built" in warned[0] and "no compiler" in warned[0]
