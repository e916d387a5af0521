"""Saved SB3 models: evaluated through the same path, loaded without unpickling."""

import json
import zipfile

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from baselines.cli import main  # noqa: E402
from baselines.evaluate import make_env, run_episode  # noqa: E402
from baselines.sb3_models import load_model  # noqa: E402


@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    env = make_env(1)
    ppo = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, device="cpu", seed=0)
    ppo.learn(64)
    ppo.save(d / "ppo")
    sac = sb3.SAC("MlpPolicy", env, learning_starts=10, buffer_size=200, device="cpu", seed=0)
    sac.learn(20)
    sac.save(d / "sac")
    from stable_baselines3.common.noise import NormalActionNoise

    td3 = sb3.TD3("MlpPolicy", env, learning_starts=10, buffer_size=200, device="cpu", seed=0,
                  action_noise=NormalActionNoise(np.zeros(8), 0.1 * np.ones(8)))
    td3.learn(20)
    td3.save(d / "td3")
    return d, {"ppo": ppo, "sac": sac, "td3": td3}


@pytest.mark.parametrize("name", ["ppo", "sac", "td3"])
def test_model_loads_and_acts_like_the_original(tiny_models, name):
    d, models = tiny_models
    env = make_env(1)
    model = load_model(str(d / name), env)
    orig = models[name]
    obs, _ = env.reset(seed=0)
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = orig.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)
    rec, _ = run_episode(env, model, seed=0)
    assert np.isfinite(rec["q_e"])


def test_cli_scores_a_saved_model(tiny_models, capsys):
    d, *_ = tiny_models
    assert main(["evaluate", "--policy", str(d / "ppo.zip"), "--scenario", "1", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert rec["policy"].endswith("ppo.zip") and "q_e" in rec


def test_models_for_other_spaces_or_with_foreign_pickles_are_refused(tiny_models, tmp_path):
    d, *_ = tiny_models
    other = make_env(1, lookahead=5)
    with pytest.raises(ValueError, match=r"observation_space of shape \(63,\); this env has"):
        load_model(str(d / "ppo.zip"), other)
    # a model file with an extra pickled entry: refused before anything is unpickled
    src = d / "ppo.zip"
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.namelist():
            payload = zin.read(item)
            if item == "data":
                data = json.loads(payload)
                data["evil"] = {":type:": "<class 'function'>", ":serialized:": "gAR9lC4="}
                payload = json.dumps(data).encode()
            zout.writestr(item, payload)
    with pytest.raises(ValueError, match=r"pickled entries \['evil'\].*refused"):
        load_model(str(bad), make_env(1))
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="not a saved SB3 model"):
        load_model(str(empty), make_env(1))


def test_sweep_scores_a_saved_model_in_worker_processes(tiny_models, tmp_path):
    """The sweep's worker processes load the model themselves: their rows equal an in-process
    evaluation of the same model on the same objects."""
    from baselines.evaluate import evaluate
    from baselines.sweep import Cell, load_maps, read_results, sweep
    from baselines.sweep_plots import write_maps

    d, *_ = tiny_models
    path = str(d / "ppo.zip")
    axes = {"radius_cm": (1.5,), "x_cm": (-0.25, 0.25), "y_cm": (4.75,), "stiffness": (1000.0,)}
    sweep([path], axes, str(tmp_path), workers=2, chunk=1)
    rows = {r["x_cm"]: r for r in read_results(str(tmp_path / "results.csv"))}
    recs = evaluate([path], [Cell(1.5, x, 4.75, 1000.0).object() for x in (-0.25, 0.25)])
    for x, rec in zip((-0.25, 0.25), recs, strict=True):
        assert rows[x]["policy"] == path
        assert rows[x]["q_e"] == rec["q_e"] and rows[x]["n_uv"] == rec["n_uv"]
    names = [p.rsplit("/", 1)[-1] for p in write_maps(load_maps(list(rows.values())),
                                                      str(tmp_path))]
    assert names == ["map_ppo.png"]
