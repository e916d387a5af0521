"""The compiled action map and observation encoding against the formulas of the env's docstring,
written out here in numpy (the vector env runs the same compiled code, so only this test checks
the encoding itself)."""

import numpy as np
import pytest

from fluidgrip_env import FluidGripEnv
from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.envs.observation import P_SCALE
from fluidgrip_env.task import E_UP


def _expected_obs(env: FluidGripEnv) -> np.ndarray:
    N, n, La, sl = env.N, env.n, env.lookahead, env.obs_slices
    cs, kk = env.get_state()["cs"], min(env.k, env.k_max)
    b = np.zeros(env.observation_space.shape, np.float32)
    c = CONTROL.views(cs, N, n)
    b[sl["angle"]] = c["phim"]
    b[sl["velocity"]] = c["omm"]
    b[sl["pressure"]] = c["pam"] * (1.0 / P_SCALE)
    b[sl["line_pressure"]] = c["plm"] * (1.0 / P_SCALE)
    b[sl["torque_estimate"]] = c["mhat"] * (1.0 / env.m_grasp)
    b[sl["contact"]] = c["contact"]
    phase = np.zeros(n)
    phase[env.part_fingers] = (env.monitor.phase - 1) / 4.0
    b[sl["phase"]] = phase
    rows = [min(k, env.k_max - 1) for k in range(kk, kk + La + 1)]  # padded with the last row
    b[sl["plan_angle"]] = env.plan.phi[rows].ravel()
    b[sl["plan_torque"]] = (env.plan.torque[rows] / env.m_grasp).ravel()
    b[sl["previous_action"]] = env.get_state()["prev_action"]
    b[sl["pump_command"]] = env.get_state()["episode"][E_UP]
    b[sl["time"]] = kk / env.k_max
    return np.clip(b, env.observation_space.low, env.observation_space.high)


@pytest.mark.parametrize("participating", [None, ("forefinger",)])
def test_observation_is_the_documented_encoding(participating):
    env = FluidGripEnv(scenario=5, participating=participating)
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = set()
    for k in range(env.k_max):
        assert np.array_equal(obs, _expected_obs(env)), f"sample {k}"
        plan = env.reference_to_action(info["plan"]["phi_r"][k][env.part_joints],
                                       info["plan"]["m_r"][k][env.part_joints])
        # the plan, nudged: the run passes contacts and phases, and some actions leave the box
        obs, *_ = env.step(plan + rng.normal(0.0, 0.3, plan.shape).astype(np.float32))
        seen.update(env.monitor.phase.tolist())
    assert np.array_equal(obs, _expected_obs(env))
    assert len(seen) >= 3  # the phase block was exercised beyond its start value


def test_action_map_is_the_documented_affine_map_in_any_batch_shape():
    env = FluidGripEnv()
    Np = env.Np
    a = np.random.default_rng(1).uniform(-1.0, 1.0, (3, 5, 2 * Np))
    phi, m = env.action_to_reference(a)
    assert phi.shape == m.shape == (3, 5, Np)
    assert np.array_equal(phi, (a[..., :Np] + 1.0) * 0.5 * env.stroke[env.part_joints])
    assert np.array_equal(m, a[..., Np:] * env.m_range[env.part_joints])
    with pytest.raises(ValueError, match=f"action must have {2 * Np} entries"):
        env.action_to_reference(np.zeros(2 * Np + 1))


def test_step_clips_the_action_and_leaves_the_callers_array_alone():
    env = FluidGripEnv()
    env.reset(seed=0)
    a = np.full(env.action_space.shape, 3.0)  # float64: a copy must be clipped, not this
    obs, *_ = env.step(a)
    assert np.all(a == 3.0)
    assert np.all(obs[env.obs_slices["previous_action"]] == 1.0)
    assert np.array_equal(env.get_state()["phi_s"], env.stroke)  # a = 1 is the end of the stroke
    a[0] = np.nan
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(a)


def test_every_form_of_an_action_steps_as_its_float64_values():
    # `step` copies float32 and float64 arrays of the right shape into its buffer directly and
    # everything else through _action_copy: both paths must give the compiled step the same
    # float64 values, bit for bit (float32 -> float64 is exact)
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1.2, 1.2, (6, 8))
    forms = {
        "float64": lambda a: a.copy(),
        "float32": lambda a: a.astype(np.float32),
        "list": lambda a: a.tolist(),
        "strided": lambda a: np.repeat(a, 2)[::2],
        "big-endian": lambda a: a.astype(">f8"),
        "int": lambda a: np.round(a).astype(np.int64),
    }
    for name, form in forms.items():
        ref, env = FluidGripEnv(), FluidGripEnv()
        ref.reset(seed=0)
        env.reset(seed=0)
        for a in acts:
            given = form(a)
            expect = np.asarray(given, np.float64).copy()
            o1, r1, *_ = ref.step(expect)
            o2, r2, *_ = env.step(given)
            assert np.array_equal(o1, o2) and r1 == r2, name
            assert np.array_equal(np.asarray(given, np.float64), expect), name  # untouched
