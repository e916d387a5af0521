"""What an attacker or a careless user tried, each answered with one line, before any work and
without half-applied state."""

import numpy as np
import pytest

from fluidgrip_env.baselines.cli import main
from fluidgrip_env.baselines.results_store import lock_folder


@pytest.mark.parametrize("argv", [
    ["train", "--algo", "ppo", "--timesteps", "64", "--no-progress"],
    ["benchmark", "--heldout", "2"],
    ["train-matrix", "--algos", "ppo", "--modes", "reference", "--seeds", "1",
     "--timesteps", "64"],
])
def test_a_folder_being_written_is_refused_to_a_second_writer(argv, tmp_path, capsys):
    # the lock is the kernel's (flock): a second open file description is refused as another
    # process would be, and the holder's folder is left as it was
    out = tmp_path / "out"
    held = lock_folder(str(out), "test")
    try:
        assert main(argv + ["--out", str(out)]) == 2
    finally:
        held.close()
    err = capsys.readouterr().err
    assert err.startswith(f"error: --out {out} is being written by another ") and \
        err.count("\n") == 1, err
    assert sorted(p.name for p in out.iterdir()) == [".lock"]


def test_set_state_restores_the_observation_too():
    import gymnasium as gym

    import fluidgrip_env  # noqa: F401

    env = gym.make("FluidGrip-v7", scenario=5, sensor_noise=True)
    u = env.unwrapped
    env.reset(seed=3)
    env.action_space.seed(3)
    for _ in range(12):
        obs, *_ = env.step(env.action_space.sample())
    snap = u.get_state()
    for _ in range(5):
        env.step(env.action_space.sample())
    assert not np.array_equal(u.core.observation, obs)
    fluidgrip_env.set_state(env, snap)
    assert np.array_equal(u.core.observation, obs)


def test_an_env_whose_first_reset_raised_still_resets_and_steps():
    import gymnasium as gym

    env = gym.make("FluidGrip-v7")
    with pytest.raises(gym.error.Error, match="Seed must be greater or equal to zero"):
        env.reset(seed=-5)
    env.reset(seed=1)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)


def test_a_vector_reset_with_a_bad_seed_changes_no_row():
    import gymnasium as gym

    envs = [gym.make_vec("FluidGrip-v7", num_envs=3) for _ in range(2)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (6, 3, 8)).astype(np.float32)
    for v in envs:
        v.reset(seed=[1, 2, 3])
        for a in actions[:3]:
            v.step(a)
    for bad in ([7, -5, 9], [7, 8, 2.5], -1):
        with pytest.raises(ValueError, match=r"seed\[\d\] must be None or an int >= 0"):
            envs[0].reset(seed=bad)
    # the row that would have been reset first goes on as in an env that never saw the call
    for a in actions[3:]:
        steps = [v.step(a) for v in envs]
        assert all(np.array_equal(x, y) for x, y in zip(steps[0][:4], steps[1][:4], strict=True))


@pytest.mark.parametrize("mode", [None, "rgb_array"])
def test_get_state_and_render_before_the_first_reset_say_so(mode):
    from fluidgrip_env import FluidGripEnv

    env = FluidGripEnv(render_mode=mode)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before get_state\(\)"):
        env.get_state()
    if mode is not None:
        with pytest.raises(RuntimeError, match=r"call reset\(\) before render\(\)"):
            env.render()
