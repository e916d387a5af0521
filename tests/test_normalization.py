"""A saved model is evaluated behind the normalisation it was trained with, wherever SB3, RL Zoo
or `fluidgrip train` put the statistics, or refused; the statistics are read without running
code."""

import json
import os
import pickle
import shutil
import zipfile

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from fluidgrip_env.baselines.evaluate import make_env  # noqa: E402
from fluidgrip_env.baselines.normalization import EMBEDDED_STATS, EMBEDDED_TRAIN, read_pickle  # noqa: E402
from fluidgrip_env.baselines.sb3_models import load_model  # noqa: E402
from fluidgrip_env.baselines.train import train  # noqa: E402

pytestmark = pytest.mark.slow  # training runs


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 64-step PPO run of `fluidgrip train` (VecNormalize on, per the packaged YAML), with
    checkpoints every 16 steps."""
    out = tmp_path_factory.mktemp("run")
    train("ppo", 64, 0, str(out), progress=False, n_envs=1)
    return out


def _obs():
    env = make_env(3)
    obs, _ = env.reset(seed=0)
    return env, obs


def _stats(path):
    return json.loads(open(path).read())


def test_a_trained_model_and_its_checkpoints_carry_their_statistics(run):
    env, obs = _obs()
    stats = _stats(run / "vecnormalize.json")
    pol = load_model(str(run / "model.zip"), env)
    assert pol._norm and np.array_equal(pol._mean, stats["mean"])
    with zipfile.ZipFile(run / "model.zip") as zf:
        assert {EMBEDDED_TRAIN, EMBEDDED_STATS} <= set(zf.namelist())
    ckpts = sorted((run / "checkpoints").glob("model_*_steps.zip"))
    assert ckpts
    for c in ckpts:
        beside = c.with_name(c.name.replace("model_", "model_vecnormalize_").replace(".zip",
                                                                                    ".json"))
        assert beside.is_file()
        cp = load_model(str(c), env)
        assert cp._norm and np.array_equal(cp._mean, _stats(beside)["mean"])


def test_a_model_copied_alone_keeps_its_normalisation(run, tmp_path):
    """A copy without the files beside it still acts on normalised observations."""
    env, obs = _obs()
    shutil.copy(run / "model.zip", tmp_path / "copy.zip")
    a = load_model(str(run / "model.zip"), env).predict(obs)[0]
    b = load_model(str(tmp_path / "copy.zip"), env).predict(obs)[0]
    assert np.array_equal(a, b)


def _strip(src, dst):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.namelist():
            if not item.startswith("fluidgrip/"):
                zout.writestr(item, zin.read(item))


def test_a_model_trained_with_normalisation_and_none_found_is_refused(run, tmp_path):
    env, _ = _obs()
    d = tmp_path / "lost"
    d.mkdir()
    _strip(run / "model.zip", d / "model.zip")  # an SB3 zip as another tool would write it
    shutil.copy(run / "train.json", d / "train.json")
    with pytest.raises(ValueError, match=r"was trained with observation normalisation "
                                         r"\(train.json\) but its statistics are not beside it"):
        load_model(str(d / "model.zip"), env)
    shutil.copy(run / "vecnormalize.pkl", d / "vecnormalize.pkl")  # SB3's pickle: read safely
    pol = load_model(str(d / "model.zip"), env)
    assert np.array_equal(pol._mean, _stats(run / "vecnormalize.json")["mean"])


def test_rl_zoo_layout_is_found_and_read_safely(tmp_path):
    """RL Zoo: <run>/<env_id>.zip beside <run>/<env_id>/vecnormalize.pkl."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env("FluidGrip-v4", n_envs=1, seed=0), norm_reward=False)
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu")
    model.learn(32)
    run = tmp_path / "ppo" / "FluidGrip-v4_1"
    (run / "FluidGrip-v4").mkdir(parents=True)
    model.save(run / "FluidGrip-v4.zip")
    venv.save(str(run / "FluidGrip-v4" / "vecnormalize.pkl"))
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = gym.make("FluidGrip-v4", scenario=3)
    pol = load_model(str(run / "FluidGrip-v4.zip"), env, action_mode="reference")
    assert pol._norm and np.array_equal(pol._mean, venv.obs_rms.mean)
    # the same actions as SB3's own path: VecNormalize.load, then the model on its output
    sb3_norm = VecNormalize.load(str(run / "FluidGrip-v4" / "vecnormalize.pkl"),
                                 DummyVecEnv([lambda: gym.make("FluidGrip-v4", scenario=3)]))
    sb3_norm.training = False
    sb3_model = sb3.PPO.load(run / "FluidGrip-v4.zip", device="cpu")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        ours = pol.predict(obs)[0]
        theirs = sb3_model.predict(sb3_norm.normalize_obs(obs[None]), deterministic=True)[0][0]
        assert np.array_equal(ours, theirs)
        obs, *_ = env.step(ours)


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_a_pickle_that_names_anything_else_is_refused(tmp_path):
    p = tmp_path / "vecnormalize.pkl"
    p.write_bytes(pickle.dumps({"obs_rms": _Evil()}))
    with pytest.raises(ValueError, match=r"not a VecNormalize file that can be read safely "
                                         r"\(UnpicklingError: it refers to (posix|os)\.system"):
        read_pickle(str(p))


class _Uninitialised:
    """Pickles as numpy.ndarray((10**8,)): 800 MB that numpy would allocate on loading."""

    def __reduce__(self):
        return (np.ndarray, ((10**8,),))


class _Inflated:
    """Pickles as an empty array whose state then declares 10**8 doubles."""

    def __reduce__(self):
        from numpy._core.multiarray import _reconstruct

        return (_reconstruct, (np.ndarray, (0,), b"b"),
                (1, (10**8,), np.dtype("f8"), False, b""))


def test_a_pickled_array_is_bounded_before_it_is_allocated(tmp_path):
    p = tmp_path / "vecnormalize.pkl"
    for bomb in (_Uninitialised(), _Inflated()):
        p.write_bytes(pickle.dumps({"obs_rms": bomb}))
        assert p.stat().st_size < 1000
        with pytest.raises(ValueError, match=r"UnpicklingError: an array of 800000000 bytes, "
                                             r"more than the 65536 accepted"):
            read_pickle(str(p))


def test_records_larger_than_a_run_writes_are_refused_unread(run, tmp_path, monkeypatch):
    # 2 MiB of numbers: far more than an observation's statistics (about 3 KB), and well inside
    # the bound on a model's members (256 MiB)
    bomb = json.dumps({"mean": [0.5] * 400_000}).encode()
    env, _ = _obs()
    copy = tmp_path / "bomb.zip"
    with zipfile.ZipFile(run / "model.zip") as zin, zipfile.ZipFile(copy, "w",
                                                                    zipfile.ZIP_DEFLATED) as z:
        for item in zin.namelist():
            z.writestr(item, bomb if item == EMBEDDED_STATS else zin.read(item))
    monkeypatch.setattr(json, "loads", lambda *a, **k: pytest.fail("parsed"))
    with pytest.raises(ValueError, match=rf"member '{EMBEDDED_STATS}' is {len(bomb)} bytes, "
                                         r"more than the 1048576 accepted"):
        load_model(str(copy), env)
    monkeypatch.undo()
    d = tmp_path / "beside"
    d.mkdir()
    _strip(run / "model.zip", d / "model.zip")
    shutil.copy(run / "train.json", d / "train.json")
    (d / "vecnormalize.json").write_bytes(bomb)
    with pytest.raises(ValueError, match=r"vecnormalize.json: larger than 1048576 bytes"):
        load_model(str(d / "model.zip"), env)
    (d / "vecnormalize.json").unlink()
    (d / "train.json").write_bytes(bomb)
    with pytest.raises(ValueError, match=r"train.json: larger than 1048576 bytes"):
        load_model(str(d / "model.zip"), env, action_mode="reference")
