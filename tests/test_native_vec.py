"""Training on the native vector env: SB3's VecEnv over FluidGripVectorEnv (`native_vec`)."""

import hashlib
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import fluidgrip_env  # noqa: E402  (registers the env ids)
from fluidgrip_env.baselines.cli import main  # noqa: E402
from fluidgrip_env.baselines.native_vec import native_vec_env  # noqa: E402
from fluidgrip_env.baselines.train import make_env, train  # noqa: E402


def test_a_reset_mask_resets_those_rows_only():
    venv = gym.make_vec(fluidgrip_env.LATEST, 3, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=4)
    for _ in range(5):
        obs, *_ = venv.step(np.zeros((3, venv.single_action_space.shape[0]), np.float32))
    mask = np.array([False, True, False])
    new, info = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(new[~mask], obs[~mask])  # the others keep their episodes
    assert new[1, venv.unwrapped.core.obs_layout.slices["time"]][0] == 0.0  # row 1 starts anew
    assert info["_object"].tolist() == [False, True, False]
    with pytest.raises(ValueError, match=r"reset_mask.*bool array of shape \(3,\)"):
        venv.reset(options={"reset_mask": np.array([1, 0, 0])})


@pytest.mark.parametrize("mode", ["reference", "phase", "residual"])
def test_rows_are_the_dummy_vec_envs_bit_for_bit(mode):
    from stable_baselines3.common.env_util import make_vec_env

    n = 3
    native = native_vec_env(fluidgrip_env.LATEST, n, seed=7, action_mode=mode)
    dummy = make_vec_env(lambda: make_env({"scenario": "random"}, mode), n_envs=n, seed=7)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ends = 0
    k_max = gym.spec(fluidgrip_env.LATEST).max_episode_steps
    for _ in range(2 * k_max + 10):  # two episode ends a row, within one step
        if mode == "phase":
            a = rng.integers(0, 5, size=(n, 2))
        else:
            a = rng.uniform(-1, 1, size=(n, native.action_space.shape[0])).astype(np.float32)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = native.step(a), dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1.dtype == r2.dtype and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for i in np.flatnonzero(d1):
            ends += 1
            np.testing.assert_array_equal(i1[i]["terminal_observation"],
                                          i2[i]["terminal_observation"])
            for key in ("is_success", "TimeLimit.truncated", "q_e", "n_uv"):
                assert i1[i][key] == i2[i][key], key
    assert ends == 2 * n


def _weights(run) -> str:
    with zipfile.ZipFile(run / "model.zip") as z:
        return hashlib.sha1(z.read("policy.pth")).hexdigest()


@pytest.mark.slow
def test_ppo_trains_the_same_weights_on_either_vec_env(tmp_path):
    for vec in ("native", "dummy"):
        train("ppo", 256, 3, str(tmp_path / vec), action_mode="residual", progress=False,
              n_envs=2, vec=vec)
    assert _weights(tmp_path / "native") == _weights(tmp_path / "dummy")


def test_a_stacked_observation_is_refused_on_the_native_vec_env(tmp_path, capsys):
    assert main(["train", "--algo", "ppo", "--timesteps", "8", "--vec", "native",
                 "--frame-stack", "2", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--vec native needs --frame-stack 1" in err and len(err.strip().splitlines()) == 1


def test_reset_options_go_to_every_row_and_per_row_ones_are_refused():
    venv = native_vec_env(fluidgrip_env.LATEST, 2, seed=0).venv  # under the VecMonitor
    venv.set_options({"scenario": 3})
    venv.reset()
    assert [r["object"]["radius"] for r in venv.reset_infos] == [0.0225, 0.0225]  # Table II
    venv.set_options([{"scenario": 3}, {"scenario": 4}])
    with pytest.raises(ValueError, match="one set of reset options"):
        venv.reset()


@pytest.mark.parametrize("mode,bad", [("residual", np.full((2, 8), np.nan)),
                                      ("residual", np.zeros((2, 7))),
                                      ("phase", np.full((2, 2), 5))])
def test_the_row_wrappers_refuse_bad_actions_in_one_line(mode, bad):
    venv = native_vec_env(fluidgrip_env.LATEST, 2, seed=0, action_mode=mode)
    venv.reset()
    with pytest.raises(ValueError, match=f"{mode} actions must be") as err:
        venv.step(bad)
    assert "\n" not in str(err.value)
