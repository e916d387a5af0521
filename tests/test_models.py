"""Saved SB3 models: evaluated through the same path, loaded without unpickling."""

import json
import zipfile

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import fluidgrip_env  # noqa: E402
from fluidgrip_env.baselines.cli import main  # noqa: E402
from fluidgrip_env.baselines.evaluate import make_env, run_episode  # noqa: E402
from fluidgrip_env.baselines.sb3_models import load_model  # noqa: E402

# model training and sweeps in workers; one crafted zip repeats a member on purpose
pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore:Duplicate name")]
# the tiny models carry no normalisation statistics, which the loader says in a warning
RAW = pytest.mark.filterwarnings("ignore:--policy .*no observation-normalisation")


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


@RAW
@pytest.mark.parametrize("name", ["ppo", "sac", "td3"])
def test_model_loads_and_acts_like_the_original(tiny_models, name):
    d, models = tiny_models
    env = make_env(1)
    model = load_model(str(d / name), env, action_mode="reference")
    orig = models[name]
    obs, _ = env.reset(seed=0)
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = orig.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)
    rec, _ = run_episode(env, model, seed=0)
    assert np.isfinite(rec["q_e"])


def test_cli_scores_a_saved_model(tiny_models, capsys):
    d, *_ = tiny_models
    assert main(["evaluate", "--policy", str(d / "ppo.zip"), "--scenario", "1", "--json",
                 "--action-mode", "reference"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert rec["policy"].endswith("ppo.zip") and "q_e" in rec


def test_models_for_other_spaces_or_with_foreign_pickles_are_refused(tiny_models, tmp_path):
    d, *_ = tiny_models
    other = make_env(1, lookahead=5)
    with pytest.raises(ValueError, match=r"observation_space of shape \(63,\); this env has"):
        load_model(str(d / "ppo.zip"), other, action_mode="reference")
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


@RAW
def test_sweep_scores_a_saved_model_in_worker_processes(tiny_models, tmp_path):
    """The sweep's worker processes load the model themselves: their rows equal an in-process
    evaluation of the same model on the same objects."""
    from fluidgrip_env.baselines.evaluate import evaluate
    from fluidgrip_env.baselines.sweep import Cell, load_maps, read_results, sweep
    from fluidgrip_env.baselines.sweep_plots import write_maps

    d, *_ = tiny_models
    path = str(d / "ppo.zip")
    axes = {"radius_cm": (1.5,), "x_cm": (-0.25, 0.25), "y_cm": (4.75,), "stiffness": (1000.0,)}
    sweep([path], axes, str(tmp_path), workers=2, chunk=1, model={"action_mode": "reference"})
    rows = {r["x_cm"]: r for r in read_results(str(tmp_path / "results.csv"))}
    recs = evaluate([path], [Cell(1.5, x, 4.75, 1000.0).object() for x in (-0.25, 0.25)],
                    model={"action_mode": "reference"})
    for x, rec in zip((-0.25, 0.25), recs, strict=True):
        assert rows[x]["policy"] == path
        assert rows[x]["q_e"] == rec["q_e"] and rows[x]["n_uv"] == rec["n_uv"]
    names = [p.rsplit("/", 1)[-1] for p in write_maps(load_maps(list(rows.values())),
                                                      str(tmp_path)) if p.endswith(".png")]
    assert names == ["map_ppo.png"]


def _rewrite(src, dst, data=None, members=None, extra=None):
    """A copy of a saved model with its `data` edited, members replaced or added."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.namelist():
            payload = zin.read(item)
            if item == "data" and data is not None:
                d = json.loads(payload)
                data(d)
                payload = json.dumps(d).encode()
            if members and item in members:
                payload = members[item]
            zout.writestr(item, payload)
        for name, payload in (extra or {}).items():
            zout.writestr(name, payload)
    return str(dst)


def test_a_crafted_model_is_bounded_before_anything_is_built(tiny_models, tmp_path,
                                                             monkeypatch):
    import fluidgrip_env.baselines.sb3_models as m

    d, *_ = tiny_models
    src = d / "ppo.zip"
    env = make_env(1)

    def huge(data):  # a 144-million-weight network, refused before it is built
        data["policy_kwargs"] = {"net_arch": [12000, 12000]}

    with pytest.raises(ValueError, match=r"net_arch must list at most 16 layer widths in "
                                         r"1..4096"):
        load_model(_rewrite(src, tmp_path / "wide.zip", data=huge), env, action_mode="reference")

    def deep(data):
        data["policy_kwargs"] = {"net_arch": [4000] * 12}

    with pytest.raises(ValueError, match=r"declares a network of ~\d+ parameters; at most"):
        load_model(_rewrite(src, tmp_path / "deep.zip", data=deep), env, action_mode="reference")

    def other(data):  # declares 32 units, the weights have 64
        data["policy_kwargs"] = {"net_arch": [32, 32]}

    with pytest.raises(ValueError, match=r"weight '.*' of shape \(64, 63\) does not fit"):
        load_model(_rewrite(src, tmp_path / "other.zip", data=other), env, action_mode="reference")
    # a member over its bound (the bound lowered so that the test writes 2 MB, not 300 MB)
    monkeypatch.setattr(m, "MAX_MEMBER_BYTES", 1 << 20)
    big = _rewrite(src, tmp_path / "big.zip", extra={"pytorch_variables.pth": bytes(2 << 20)})
    with pytest.raises(ValueError, match=r"member 'pytorch_variables.pth' is 2097152 bytes, "
                                         r"more than"):
        load_model(big, env, action_mode="reference")


def test_damaged_or_malformed_model_files_give_one_line_errors(tiny_models, tmp_path):
    d, *_ = tiny_models
    src = d / "ppo.zip"
    env = make_env(1)
    deep = ("[" * 100000 + "]" * 100000).encode()
    cases = [
        (_rewrite(src, tmp_path / "deep.zip", members={"data": deep}), "is not JSON"),
        (_rewrite(src, tmp_path / "list.zip", members={"data": b"[1, 2]"}),
         "not a JSON object"),
        (_rewrite(src, tmp_path / "space.zip",
                  data=lambda dd: dd.update(observation_space=7)), "observation_space of shape"),
        (_rewrite(src, tmp_path / "pth.zip", members={"policy.pth": b"not a torch file"}),
         "policy.pth is no state dict of tensors"),
    ]
    # a flipped byte inside a stored member: the CRC catches it
    crc = tmp_path / "crc.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(crc, "w", zipfile.ZIP_STORED) as zout:
        for item in zin.namelist():
            zout.writestr(item, zin.read(item))
    raw = bytearray(crc.read_bytes())
    info = zipfile.ZipFile(crc).getinfo("policy.pth")
    raw[info.header_offset + 30 + len(info.filename) + 100] ^= 0xFF
    crc.write_bytes(bytes(raw))
    cases.append((str(crc), "member 'policy.pth' is damaged"))
    for path, match in cases:
        with pytest.raises(ValueError, match=match) as exc:
            load_model(path, env, action_mode="reference")
        text = str(exc.value)
        assert "\n" not in text and "weights_only" not in text, text


def test_malformed_sidecars_are_refused_by_name(tiny_models, tmp_path):
    import shutil

    d, *_ = tiny_models
    env = make_env(1)
    for name, body, match in [
        ("train.json", "[" * 100000, "train.json is not JSON"),
        ("train.json", '{"env_id": 3}', "env_id must be a string"),
        ("vecnormalize.json", '{"mean": [0], "var": [1], "epsilon": 1e-8, "clip_obs": 10}',
         "mean must be a list of 63 finite numbers"),
        ("vecnormalize.json", json.dumps({"mean": [0] * 63, "var": [-1] * 63,
                                          "epsilon": 1e-8, "clip_obs": 10}),
         "var must be >= 0"),
    ]:
        run = tmp_path / name.split(".")[0]
        run.mkdir(exist_ok=True)
        shutil.copy(d / "ppo.zip", run / "model.zip")
        (run / name).write_text(body)
        with pytest.raises(ValueError, match=match):
            load_model(str(run / "model.zip"), env, action_mode="reference")


def test_a_box_model_without_a_record_needs_its_action_mode(tiny_models, capsys):
    d, *_ = tiny_models
    with pytest.raises(ValueError, match=r"fit the reference and the residual mode.*"
                                         r"--action-mode"):
        load_model(str(d / "ppo.zip"), make_env(1))
    assert main(["evaluate", "--policy", str(d / "ppo.zip"), "--scenario", "1"]) == 2
    assert "pass --action-mode" in capsys.readouterr().err


def test_unknown_members_and_a_large_total_are_refused_before_reading(tiny_models, tmp_path,
                                                                      monkeypatch):
    import fluidgrip_env.baselines.sb3_models as m

    d, *_ = tiny_models
    env = make_env(1)
    odd = _rewrite(d / "ppo.zip", tmp_path / "odd.zip", extra={"payload.bin": b"x"})
    with pytest.raises(ValueError, match=r"holds members that no saved SB3 model has: "
                                         r"\['payload.bin'\]"):
        load_model(odd, env, action_mode="reference")
    # the total bound, lowered so that the test's model passes it by a few bytes; nothing is
    # read before the refusal
    total = sum(i.file_size for i in zipfile.ZipFile(d / "ppo.zip").infolist())
    monkeypatch.setattr(m, "MAX_TOTAL_BYTES", total - 1)
    monkeypatch.setattr(zipfile.ZipFile, "open", lambda *a, **k: pytest.fail("read"))
    with pytest.raises(ValueError, match=rf"unpacks to {total} bytes, more than the "
                                         rf"{total - 1} accepted"):
        load_model(str(d / "ppo.zip"), env, action_mode="reference")


def test_statistics_under_another_name_are_named_or_warned_of(tmp_path, capsys):
    """A plain-SB3 model trained behind VecNormalize whose statistics lie beside it as
    sb3_vecnorm.pkl: without --vecnormalize one line warns; with it they are used."""
    import warnings

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env(fluidgrip_env.LATEST, n_envs=1, seed=0), norm_reward=False)
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu")
    model.learn(32)
    model.save(tmp_path / "agent.zip")
    venv.save(str(tmp_path / "sb3_vecnorm.pkl"))
    env = make_env(3)
    with pytest.warns(UserWarning, match=r"no observation-normalisation statistics.*"
                                         r"--vecnormalize PATH"):
        raw = load_model(str(tmp_path / "agent.zip"), env, action_mode="reference")
    assert not raw._norm
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pol = load_model(str(tmp_path / "agent.zip"), env, action_mode="reference",
                         vecnormalize=str(tmp_path / "sb3_vecnorm.pkl"))
    assert pol._norm and np.array_equal(pol._mean, venv.obs_rms.mean)
    argv = ["evaluate", "--policy", str(tmp_path / "agent.zip"), "--scenario", "3",
            "--action-mode", "reference", "--json"]
    assert main(argv) == 0
    warned = [x for x in capsys.readouterr().err.splitlines() if x.startswith("warning:")]
    assert len(warned) == 1 and "scored on raw observations" in warned[0]
    assert main([*argv, "--vecnormalize", str(tmp_path / "sb3_vecnorm.pkl")]) == 0
    assert "warning:" not in capsys.readouterr().err


@RAW
def test_a_model_file_never_names_a_module_to_import(tiny_models, tmp_path, monkeypatch):
    # SB3's load would hand the `env` of the file's data to gym.make, which imports
    # "module:EnvId"; a module beside the model then runs on loading
    d, models = tiny_models
    marker = tmp_path / "ran"
    (tmp_path / "fg_planted.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    planted = _rewrite(d / "ppo.zip", tmp_path / "planted.zip",
                       data=lambda dd: dd.update(env="fg_planted:Planted-v0"))
    env = make_env(1)
    model = load_model(planted, env, action_mode="reference")
    assert not marker.exists()
    obs, _ = env.reset(seed=0)
    assert np.array_equal(model.predict(obs)[0], models["ppo"].predict(obs, deterministic=True)[0])
