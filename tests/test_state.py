"""get_state / set_state: a malformed snapshot is refused before anything changes; a wrapped
env is restored with its TimeLimit count."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env
from fluidgrip_env import FluidGripEnv
from fluidgrip_env.params import GripperParams, SimParams


def _stepped_env(k: int = 10):
    env = FluidGripEnv(scenario=1)
    env.reset(seed=0)
    for _ in range(k):
        env.step(np.zeros(env.action_space.shape, np.float32))
    return env


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


def _bad_snapshots(s):
    """Each entry of the snapshot broken in a way that once corrupted the heap, ran on garbage
    or left the env half restored."""
    def edit(**kw):
        return {**s, **kw}

    yield "cs", edit(cs=s["cs"][:3])              # the kernels would write past its end
    yield "x", edit(x=s["x"][:3])                 # ran on whatever followed it
    yield "x", edit(x=np.full_like(s["x"], np.nan))
    yield "episode", edit(episode=s["episode"].astype(np.float32))
    yield "history", edit(history=s["history"][:5])
    yield "flag_queue", edit(flag_queue=np.zeros((3, 2)))
    yield "prev_action", edit(prev_action=list(s["prev_action"]))
    yield "v0", edit(v0=float("nan"))
    yield "object", edit(object="cylinder")
    yield "monitor", edit(monitor={**s["monitor"], "phase": np.array([7, 1])})
    yield "monitor", edit(monitor={**s["monitor"], "k_sp3": -5})
    yield "rng", edit(rng={"bit_generator": "PCG64", "state": 3})
    ep = s["episode"].copy()
    ep[0] = 1e9  # a sample count past the plan
    yield "episode", edit(episode=ep)
    yield "keys", {k: v for k, v in s.items() if k != "cs"}
    yield "keys", edit(extra=1)
    # the checks a step applies, and types that float() or int() would take
    yield "reached", edit(monitor={**s["monitor"], "reached": [True]})
    yield "k_sp3", edit(monitor={**s["monitor"], "k_sp3": True})
    yield "x", edit(x=np.full_like(s["x"], 1e300))
    angles = s["x"].copy()
    angles[:4] = 1e3
    yield "angle", edit(x=angles)
    fast = s["x"].copy()
    fast[4] = 1e4
    yield "joint speed", edit(x=fast)
    yield "prev_action", edit(prev_action=np.full_like(s["prev_action"], 3e38))
    yield "v0", edit(v0="1")
    yield "params", edit(params=replace(s["params"], sim=SimParams(substeps=40)))
    rng = {**s["rng"], "state": {**s["rng"]["state"], "inc": "x"}}
    yield "['rng']['state']['inc']", edit(rng=rng)


def test_every_malformed_snapshot_is_refused_and_the_env_is_untouched():
    env = _stepped_env()
    good = env.get_state()
    for what, bad in _bad_snapshots(good):
        env.step(np.zeros(env.action_space.shape, np.float32))
        before = env.get_state()
        with pytest.raises((ValueError, TypeError)) as exc:
            env.set_state(bad)
        assert what in str(exc.value) or what == "keys", (what, exc.value)
        assert _same(before, env.get_state()), what
    env.set_state(good)
    assert _same(good, env.get_state())


def test_a_restored_env_steps_like_the_original():
    env = _stepped_env()
    s = env.get_state()
    a = np.linspace(-1, 1, env.action_space.shape[0]).astype(np.float32)
    first = [env.step(a)[:2] for _ in range(5)]
    env.set_state(s)
    again = [env.step(a)[:2] for _ in range(5)]
    for (o1, r1), (o2, r2) in zip(first, again, strict=True):
        assert np.array_equal(o1, o2) and r1 == r2


def test_a_wrapped_env_is_restored_with_its_time_limit():
    env = gym.make("FluidGrip-v4")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(30):
        env.step(zero)
    s = env.unwrapped.get_state()
    for _ in range(10):
        env.step(zero)
    fluidgrip_env.set_state(env, s)
    n = 0
    while True:
        *_, term, trunc, _ = env.step(zero)
        n += 1
        if term or trunc:
            break
    assert n == env.unwrapped.k_max - 30  # the TimeLimit counts from the snapshot's sample
    with pytest.raises(TypeError, match="must wrap a FluidGripEnv"):
        fluidgrip_env.set_state(gym.make("CartPole-v1"), s)


def test_a_snapshot_restores_into_a_fresh_env_that_was_never_reset():
    a = _stepped_env(5)
    b = FluidGripEnv(scenario=1)
    b.set_state(a.get_state())
    ones = np.ones(a.action_space.shape, np.float32)
    for _ in range(a.k_max - 5):
        ra, rb = a.step(ones), b.step(ones)
        assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1] and ra[4]["q_e"] == rb[4]["q_e"]


def test_a_restore_that_fails_halfway_leaves_the_env_as_it_was(monkeypatch):
    env = _stepped_env(20)
    s = _stepped_env(5).get_state()
    before = env.get_state()

    def broken(state):  # the monitor's part of a restore raises after the plant's
        raise IndexError("monitor")

    monkeypatch.setattr(env.core.monitor, "set_state", broken)
    with pytest.raises(IndexError):
        env.set_state(s)
    monkeypatch.undo()
    assert _same(before, env.get_state()) and env.k == 20


def test_a_restored_gym_make_env_steps_under_the_passive_checker():
    a = gym.make("FluidGrip-v4", scenario=1)
    a.reset(seed=0)
    for _ in range(5):
        a.step(np.zeros(a.action_space.shape, np.float32))
    b = gym.make("FluidGrip-v4", scenario=1)  # never reset: its checker holds no reset data
    fluidgrip_env.set_state(b, a.unwrapped.get_state())
    ones = np.ones(a.action_space.shape, np.float32)
    ra, rb = a.step(ones), b.step(ones)
    assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1] and b.unwrapped.k == 6


def _chambers_of(compliance):
    p = GripperParams()
    return replace(p, fingers=tuple(
        replace(f, joints=tuple(replace(j, compliance=compliance) for j in f.joints))
        for f in p.fingers))


def test_a_frame_after_a_divergence_shows_the_rolled_back_state():
    env = gym.make("FluidGrip-v4", scenario=3, params=_chambers_of(1e-15),
                   render_mode="rgb_array")
    env.reset(seed=0)
    *_, term, _, info = env.step(np.ones(env.action_space.shape, np.float32))
    assert term and "diverged" in info["failure"]
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    # the chamber pressures drawn are those of the state rolled back to
    u = env.unwrapped
    p = u.core.readings()["chamber_pressures"]
    assert np.all(np.isfinite(p)) and np.array_equal(p, u.sim.chamber_pressures())


def test_a_pump_that_stalls_past_the_checked_limit_is_refused():
    from fluidgrip_env.params import HydraulicParams

    # 1e-3 m^3/s against 1e-15 m^3/(s Pa): a stall at 1e12 Pa, whose return moved with the
    # substeps unflagged
    with pytest.raises(ValueError, match=r"stall pressure, must be at most 6e\+06 Pa, got "
                                         r"1e\+12 Pa"):
        GripperParams(hydraulics=HydraulicParams(pump_flow=1e-3, pump_slip=1e-15))
    GripperParams(hydraulics=HydraulicParams(pump_flow=4.8e-5))  # 6e6 Pa: at the bound
