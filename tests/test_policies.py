"""Any policy through evaluate and the paired benchmark (issue 47, item 1): every SPEC form, a
Python policy, labels, batched evaluation of saved models, progress lines."""

import json
import shutil

import pytest

sb3 = pytest.importorskip("stable_baselines3")

import fluidgrip_env  # noqa: E402
from fluidgrip_env.baselines.batched import BATCH, batched_records  # noqa: E402
from fluidgrip_env.baselines.benchmark import compare_policies, heldout_objects  # noqa: E402
from fluidgrip_env.baselines.cli import main  # noqa: E402
from fluidgrip_env.baselines.evaluate import evaluate, make_env  # noqa: E402
from fluidgrip_env.baselines.specs import resolve  # noqa: E402

LATEST = fluidgrip_env.LATEST
# the models here carry no normalisation statistics, which the loader says in a warning
pytestmark = pytest.mark.filterwarnings("ignore:--policy .*no observation-normalisation")

ZOO_ARGS = """!!python/object/apply:collections.OrderedDict
- - - algo
    - ppo
  - - env
    - {env}
  - - seed
    - 7
"""


@pytest.fixture(scope="module")
def zero_model(tmp_path_factory):
    """A PPO model, never published, whose network outputs exactly 0 for every observation: its
    actions are the same whether predicted one row or many at a time, so a batched episode
    must equal the one-by-one episode bit for bit."""
    d = tmp_path_factory.mktemp("zero")
    model = sb3.PPO("MlpPolicy", make_env(1), n_steps=64, batch_size=32, device="cpu", seed=0)
    for p in model.policy.parameters():
        p.data.zero_()
    model.save(d / "zero.zip")
    return d / "zero.zip"


def _run(folder, src, record: dict):
    folder.mkdir()
    shutil.copy(src, folder / "model.zip")
    (folder / "train.json").write_text(json.dumps({"algo": "ppo", "env_id": LATEST, **record}))
    return str(folder)


def test_every_spec_form_resolves_to_its_model_and_label(zero_model, tmp_path, monkeypatch):
    run = _run(tmp_path / "run", zero_model, {"seed": 3, "action_mode": "residual",
                                              "residual_scale": 0.1})
    s = resolve(run)
    assert (s.kind, s.group, s.member, s.target) == ("model", "ppo-residual-r0.1", "seed3",
                                                     f"{run}/model.zip")
    # a checkpoint of that run: the run's label, and the env-steps at the checkpoint (the
    # benchmark's "timesteps"), not the run's budget
    (tmp_path / "run" / "checkpoints").mkdir()
    ckpt = tmp_path / "run" / "checkpoints" / "model_4500_steps.zip"
    shutil.copy(zero_model, ckpt)
    s = resolve(str(ckpt))
    assert (s.group, s.member, s.record["timesteps_run"]) == ("ppo-residual-r0.1", "seed3", 4500)
    assert "timesteps_run" not in resolve(run).record
    # a lone zip in a folder, and a zip without records: its name, the mode from the caller
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(zero_model, lone / "mine.zip")
    with pytest.raises(ValueError, match="pass --action-mode reference or --action-mode "
                                         "residual"):
        resolve(str(lone))
    s = resolve(str(lone), "reference")
    assert (s.group, s.member, s.record["action_mode"]) == ("mine", "mine", "reference")
    # an RL Zoo experiment: logs/<algo>/<env>_<n>/<env>.zip beside <env>/args.yml
    zoo = tmp_path / "logs" / "ppo" / f"{LATEST}_2"
    (zoo / LATEST).mkdir(parents=True)
    shutil.copy(zero_model, zoo / f"{LATEST}.zip")
    (zoo / LATEST / "args.yml").write_text(ZOO_ARGS.format(env=LATEST))
    s = resolve(str(zoo))
    assert (s.group, s.member, s.record["action_mode"]) == ("zoo-ppo", "seed7", "reference")
    assert s.target == str(zoo / f"{LATEST}.zip")
    # module:attr, a class built with the env
    (tmp_path / "my_policies_0.py").write_text(
        "from fluidgrip_env.policies import PetriNetCoordination\n"
        "class Mine(PetriNetCoordination):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    s = resolve("my_policies_0:Mine")
    assert (s.kind, s.group) == ("python", "Mine")
    for bad, match in (("no/such", "no such file or folder"),
                       ("my_policies_0:Nope", "has no attribute Nope"),
                       ("nomodule_xyz:A", "cannot import nomodule_xyz"),
                       (str(tmp_path / "logs"), "a folder without model.zip")):
        with pytest.raises(ValueError, match=match):
            resolve(bad)


def test_evaluate_takes_a_run_folder_a_zoo_folder_and_a_python_policy(zero_model, tmp_path,
                                                                      monkeypatch, capsys):
    run = _run(tmp_path / "run", zero_model, {"seed": 0, "action_mode": "residual"})
    (tmp_path / "my_policies_1.py").write_text(
        "from fluidgrip_env.policies import PetriNetCoordination as Mine\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["evaluate", "--scenario", "3", "--json", "--policy", "petri-net",
                 "--policy", run, "--policy", "my_policies_1:Mine"]) == 0
    recs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["policy"] for r in recs] == ["petri-net", run, "my_policies_1:Mine"]
    # a zero residual and the Petri net under another name are the Petri net
    for r in recs[1:]:
        assert (r["q_e"], r["n_uv"], r["phases"]) == (recs[0]["q_e"], recs[0]["n_uv"],
                                                      recs[0]["phases"])
    # a Python object with predict, passed as itself
    from fluidgrip_env.policies import NoCoordination

    env = make_env(2)
    got = evaluate([NoCoordination(env), "no-coordination"], [2])
    assert got[0]["q_e"] == got[1]["q_e"] and got[0]["policy"] == "NoCoordination"


def test_a_batched_episode_is_the_one_by_one_episode(zero_model, tmp_path):
    residual = resolve(_run(tmp_path / "res", zero_model, {"seed": 0, "action_mode": "residual"}))
    reference = resolve(_run(tmp_path / "ref", zero_model, {"seed": 0,
                                                            "action_mode": "reference"}))
    n, seed = 5, 4321
    objects = heldout_objects(n, seed)
    for spec, serial in ((residual, evaluate(["petri-net"], objects, env_id=LATEST)),
                         (reference, evaluate([reference], objects, env_id=LATEST))):
        got = batched_records(spec, n, seed, LATEST)
        assert len(got) == n
        for b, s in zip(got, serial, strict=True):
            assert b["object"] == s["object"]  # row i is the held-out object i
            for k in ("q_e", "n_uv", "n_up", "dx_cm", "dy_cm", "phases", "is_success", "return"):
                assert b[k] == s[k], k  # exact: the network's output is 0 at any batch size
    # an object's record does not depend on how many objects are asked for (full batches)
    more = batched_records(residual, BATCH + 1, seed, LATEST)
    assert more[:n] == batched_records(residual, n, seed, LATEST)


def test_three_copies_of_one_model_add_no_evidence_to_the_pool(zero_model, tmp_path):
    runs = [_run(tmp_path / f"s{k}", zero_model, {"seed": k, "action_mode": "reference"})
            for k in range(3)]
    res = compare_policies(runs, 3, LATEST, heldout_seed=77)
    rows = {r["member"]: r for r in res.paired if r["group"] == "ppo"}
    assert sorted(rows) == ["pooled", "seed0", "seed1", "seed2"]
    assert rows["pooled"]["objects"] == 3  # objects, not seeds x objects
    for k in ("only", "only_reference", "p", "d_q_e"):
        assert rows["pooled"][k] == pytest.approx(rows["seed0"][k], rel=1e-12)


def test_the_benchmark_takes_policies_and_says_what_finished(zero_model, tmp_path, capsys,
                                                           monkeypatch):
    (tmp_path / "my_policies_4.py").write_text(
        "from fluidgrip_env.policies import NoCoordination\n"
        "def build(env):\n    return NoCoordination(env)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    run = _run(tmp_path / "run", zero_model, {"seed": 0, "action_mode": "residual"})
    out = tmp_path / "out"
    assert main(["benchmark", "--policy", run, "--policy", "my_policies_4:build",
                 "--heldout", "2", "--out", str(out)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "episodes, success" in line]
    # off a terminal: a line per policy and set as each finishes (4 policies x 2 sets)
    assert len(err) == 8
    assert err[-1].startswith("build build: 2 heldout episodes") and "(32/32 episodes" in err[-1]
    paired = {r["group"]: r for r in json.loads((out / "benchmark.json").read_text())["paired"]}
    # the factory builds the plan, the zero residual is the Petri net
    assert paired["build"]["success"] == paired["no-coordination"]["success"]
    assert paired["ppo-residual"]["only"] == paired["ppo-residual"]["only_reference"] == 0
    # the scripted baselines always run; naming one is refused before anything is made
    assert main(["benchmark", "--policy", "petri-net", "--heldout", "2",
                 "--out", str(tmp_path / "o2")]) == 2
    assert "are benchmarked always" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()


@pytest.mark.slow  # spawns two worker processes
def test_module_policies_reach_worker_processes(tmp_path, monkeypatch):
    (tmp_path / "my_policies_5.py").write_text(
        "from fluidgrip_env.policies import PetriNetCoordination as Mine\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # the spawned workers import it too
    monkeypatch.syspath_prepend(str(tmp_path))
    res = compare_policies(["my_policies_5:Mine"], 2, LATEST, workers=2)
    mine = next(r for r in res.paired if r["group"] == "Mine")
    assert (mine["only"], mine["only_reference"], mine["d_q_e"]) == (0, 0, 0.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"n_heldout": 0}, r"--heldout must be an integer in \[1, 100000\], got 0"),
    ({"n_heldout": 2.5}, r"--heldout must be an integer"),
    ({"workers": 0}, r"--workers must be an integer in \[1, 4096\]"),
    ({"heldout_seed": -1}, r"--heldout-seed must be an integer"),
])
def test_the_python_comparison_refuses_bad_arguments_before_any_episode(kwargs, match):
    args = {"n_heldout": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        compare_policies([], args.pop("n_heldout"), LATEST, **args)
