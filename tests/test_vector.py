"""The native vector env against SyncVectorEnv of single envs: the same results, bit for bit."""

from dataclasses import replace

import gymnasium as gym
import numba
import numpy as np
import pytest

from fluidgrip_env.envs.vector import FluidGripVectorEnv
from fluidgrip_env.params import GripperParams, SimParams


def _same(a, b, path=""):
    """Infos equal key for key (masks included), arrays equal in dtype, shape and every bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for k in a:
            _same(a[k], b[k], f"{path}/{k}")
        return
    if a is None or b is None:
        assert a is b, path
        return
    a, b = np.asarray(a), np.asarray(b)
    assert (a.dtype, a.shape) == (b.dtype, b.shape), (path, a.dtype, b.dtype, a.shape, b.shape)
    if a.dtype == object:
        for x, y in zip(a.ravel(), b.ravel(), strict=True):
            _same(x, y, path + "[]")
    else:
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), path


def _run_both(n, steps, seed, actions=None, **kwargs):
    vec = gym.make_vec("FluidGrip-v4", num_envs=n, vectorization_mode="vector_entry_point",
                       **kwargs)
    ref = gym.make_vec("FluidGrip-v4", num_envs=n, vectorization_mode="sync", **kwargs)
    assert isinstance(vec, FluidGripVectorEnv)
    o1, i1 = vec.reset(seed=seed)
    o2, i2 = ref.reset(seed=seed)
    assert np.array_equal(o1, o2)
    _same(i1, i2)
    rng = np.random.default_rng(seed)
    ends = 0
    for t in range(steps):
        # beyond [-1, 1] too: both clip the same way
        a = rng.uniform(-1.2, 1.2, vec.action_space.shape).astype(np.float32)
        if actions is not None:
            a = actions
        r1, r2 = vec.step(a), ref.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), t
        _same(r1[4], r2[4], f"step {t}")
        ends += int(np.sum(r1[2] | r1[3]))
    return ends


@pytest.mark.parametrize("kwargs", [
    {"scenario": "random"},
    {"scenario": "random", "sensor_noise": True, "detection_delay": 2},
    {"scenario": 5, "participating": ("thumb",), "detection": "ideal"},
])
def test_vector_env_equals_sync_vector_env(kwargs):
    # 150 steps: two whole episodes of 70 per env and the autoresets between them
    assert _run_both(3, 150, seed=3, **kwargs) == 6


def test_vector_env_equals_sync_vector_env_through_failures(three_joint_hand):
    """A plant that diverges in its first sample: termination, failure info and episode
    metrics every other step, autoreset in between."""
    p = replace(three_joint_hand, sim=SimParams(substeps=50))
    assert _run_both(2, 6, seed=0, scenario="random", params=p) == 6


def test_rows_that_end_apart_give_the_infos_of_sync_vector_env():
    """Row 0 diverges at every sample (chambers of 1e-15 m^3/Pa filled at full flow), row 1
    closes slowly and lives on: row 0 autoresets while row 1 steps, and the entries that row 0
    lacks then (its `phases` among them) are None, as SyncVectorEnv has them, not 0."""
    p = GripperParams()
    stiff = tuple(replace(f, joints=tuple(replace(j, compliance=1e-15) for j in f.joints))
                  for f in p.fingers)
    actions = np.stack([np.ones(8, np.float32), -np.ones(8, np.float32)])
    assert _run_both(2, 12, seed=0, actions=actions, scenario=3,
                     params=replace(p, fingers=stiff)) == 6


def test_rows_on_one_thread_equal_rows_on_all():
    """The rows are stepped on numba's threads; one thread must give the same bits (each row
    writes only its own state), including autoresets and the noise drawn per row."""
    kw = {"num_envs": 5, "vectorization_mode": "vector_entry_point", "scenario": "random",
          "sensor_noise": True}
    one = gym.make_vec("FluidGrip-v4", **kw)  # the default: one thread
    many = gym.make_vec("FluidGrip-v4", num_threads=numba.config.NUMBA_NUM_THREADS, **kw)
    assert many.num_threads == numba.config.NUMBA_NUM_THREADS and one.num_threads == 1
    o1, _ = one.reset(seed=7)
    o2, _ = many.reset(seed=7)
    assert np.array_equal(o1, o2)
    rng = np.random.default_rng(7)
    for t in range(80):
        a = rng.uniform(-1, 1, one.action_space.shape).astype(np.float32)
        r1, r2 = one.step(a), many.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.array_equal(x, y), t
        _same(r1[4], r2[4], f"step {t}")


def test_make_vec_defaults_to_the_native_env():
    env = gym.make_vec("FluidGrip-v4", num_envs=2)
    assert isinstance(env, FluidGripVectorEnv) and env.observation_space.shape == (2, 63)


@pytest.mark.parametrize("kwargs,match", [
    ({"num_envs": 0}, r"num_envs must be an integer in \[1, 100000\]"),
    ({"num_envs": 2, "max_episode_steps": 0}, r"max_episode_steps must be an integer"),
    ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode must be None"),
    ({"num_envs": 2, "integrator": "radau"}, "integrator must be 'rk4'"),
    ({"num_envs": 2, "lookahead": -1}, r"lookahead must be an integer in \[0, 20\]"),
    ({"num_envs": 2, "num_threads": 0}, r"num_threads must be an integer in \[1, "),
    ({"num_envs": 2, "num_threads": numba.config.NUMBA_NUM_THREADS + 1},
     r"num_threads must be an integer in \[1, "),
])
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FluidGripVectorEnv(**kwargs)


def test_bad_actions_and_order_are_refused():
    env = FluidGripVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 8), np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 8\)"):
        env.step(np.zeros((3, 8), np.float32))
    a = np.zeros((2, 8), np.float32)
    a[1, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(a)
    with pytest.raises(ValueError, match="2 seeds"):
        env.reset(seed=[1, 2, 3])


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_the_callers_numba_thread_count_is_left_as_it_was():
    env = gym.make_vec("FluidGrip-v4", num_envs=2, num_threads=2)
    env.reset(seed=0)
    numba.set_num_threads(1)
    try:
        env.step(np.zeros(env.action_space.shape, np.float32))
        assert numba.get_num_threads() == 1
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def _child_steps(q):
    env = gym.make_vec("FluidGrip-v4", num_envs=3)
    env.reset(seed=2)
    q.put(env.step(np.zeros(env.action_space.shape, np.float32))[0])


def test_a_child_forked_after_threaded_steps_still_steps():
    """numba's GNU OpenMP layer terminates a forked child that starts threads after its parent
    did; the vector env then steps the child's rows on one thread, with the same result."""
    import multiprocessing as mp

    env = gym.make_vec("FluidGrip-v4", num_envs=3)
    env.reset(seed=2)
    obs = env.step(np.zeros(env.action_space.shape, np.float32))[0]
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child_steps, args=(q,))
    p.start()
    child_obs = q.get(timeout=120)
    p.join(60)
    assert p.exitcode == 0 and np.array_equal(child_obs, obs)
