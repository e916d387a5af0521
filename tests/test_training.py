"""Training through `fluidgrip train`, RL Zoo, and the benchmark's aggregation."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import fluidgrip_env
from fluidgrip_env.baselines.benchmark import aggregate, flatten  # noqa: E402
from fluidgrip_env.baselines.cli import main  # noqa: E402

pytestmark = pytest.mark.slow  # training runs


@pytest.mark.parametrize("algo,steps", [("ppo", 256), ("sac", 200)])
def test_short_run_gives_a_model_that_evaluate_scores(tmp_path, capsys, algo, steps):
    out = tmp_path / algo
    assert main(["train", "--algo", algo, "--timesteps", str(steps), "--seed", "3",
                 "--out", str(out), "--no-progress"]) == 0
    for f in ("model.zip", "vecnormalize.json", "vecnormalize.pkl", "train.json"):
        assert (out / f).is_file()
    assert (out / "eval" / "evaluations.npz").is_file()
    assert any((out / "tb").iterdir())  # TensorBoard logs
    meta = json.loads((out / "train.json").read_text())
    assert meta["algo"] == algo and meta["timesteps"] == steps
    # hyperparameters as JSON values, not their repr strings
    assert isinstance(meta["hyperparams"]["learning_rate"], float)
    assert isinstance(meta["hyperparams"]["gamma"], float)
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(out / "model.zip"), "--scenario", "3",
                 "--json"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert math.isfinite(rec["q_e"]) and rec["policy"].endswith("model.zip")


def test_phase_action_ppo_trains_and_evaluates(tmp_path, capsys):
    out = tmp_path / "phase"
    assert main(["train", "--algo", "ppo", "--action-mode", "phase", "--timesteps", "128",
                 "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(out / "model.zip"), "--scenario", "5",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[0])["scenario"] == 5
    assert main(["train", "--algo", "sac", "--action-mode", "phase", "--timesteps", "10",
                 "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "needs discrete actions" in capsys.readouterr().err


def test_residual_ppo_trains_and_evaluates_behind_its_wrapper(tmp_path, capsys):
    out = tmp_path / "residual"
    assert main(["train", "--algo", "ppo", "--action-mode", "residual", "--residual-scale",
                 "0.1", "--timesteps", "128", "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "train.json").read_text())
    assert meta["action_mode"] == "residual" and meta["residual_scale"] == 0.1
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(out / "model.zip"), "--scenario", "5",
                 "--json"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert rec["scenario"] == 5 and math.isfinite(rec["q_e"])
    assert main(["train", "--algo", "ppo", "--action-mode", "residual", "--residual-scale",
                 "5", "--timesteps", "10", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "residual scale must be" in capsys.readouterr().err


def test_a_frame_stacked_policy_is_evaluated_behind_the_same_stack(tmp_path, capsys):
    out = tmp_path / "stack"
    assert main(["train", "--algo", "ppo", "--frame-stack", "3", "--action-mode", "residual",
                 "--timesteps", "128", "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "train.json").read_text())
    assert meta["frame_stack"] == 3
    stats = json.loads((out / "vecnormalize.json").read_text())
    assert len(stats["mean"]) == 3 * 63  # normalised over the stacked observation
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(out / "model.zip"), "--scenario", "6",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[0])["scenario"] == 6
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--algo", "ppo", "--frame-stack", "17", "--timesteps", "10",
              "--out", str(tmp_path / "x"), "--no-progress"])
    assert exit_.value.code == 2 and "--frame-stack" in capsys.readouterr().err


def test_a_recurrent_policy_trains_and_carries_its_state_through_an_episode(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    import gymnasium as gym

    from fluidgrip_env.baselines.evaluate import make_policy, policy_env, run_episode

    out = tmp_path / "rppo"
    assert main(["train", "--algo", "rppo", "--timesteps", "256", "--out", str(out),
                 "--no-progress"]) == 0
    name = str(out / "model.zip")
    env = policy_env(name, gym.make(fluidgrip_env.LATEST, scenario=1))
    policy = make_policy(name, env)
    assert policy.recurrent
    rec, _ = run_episode(env, policy, seed=0)
    assert math.isfinite(rec["q_e"]) and policy._state is not None
    h1 = np.array(policy._state[0])
    run_episode(env, policy, seed=0)  # a new episode starts from a reset state: same end
    assert np.array_equal(np.array(policy._state[0]), h1)
    capsys.readouterr()
    assert main(["evaluate", "--policy", name, "--scenario", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[0])["scenario"] == 4


def test_rl_zoo_trains_with_the_packaged_hyperparameters(tmp_path):
    from importlib import resources, util

    # find, not import: importing rl_zoo3 patches Gymnasium's TimeLimit for the whole process
    if util.find_spec("rl_zoo3") is None:
        pytest.skip("rl_zoo3 is not installed")

    # the README's command, from a folder of one's own: the packaged file's path from the
    # package, the logs under runs/
    conf = subprocess.run([sys.executable, "-m", "fluidgrip_env.baselines.hyperparams", "ppo"],
                          check=True, capture_output=True, text=True, cwd=tmp_path).stdout.strip()
    assert conf == str(resources.files("fluidgrip_env.baselines.hyperparams").joinpath("ppo.yml"))
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "FluidGrip-v4",
           "--gym-packages", "fluidgrip_env", "--conf-file", conf, "-n", "256",
           "--log-folder", "runs/zoo", "--seed", "0", "-params", "n_steps:64",
           "batch_size:64", "n_envs:2"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]  # no logs/ beside it
    (model,) = tmp_path.glob("runs/zoo/ppo/FluidGrip-v4_*/FluidGrip-v4.zip")
    # the experiment folder is a policy SPEC: its final model, labelled by args.yml
    from fluidgrip_env.baselines.specs import resolve

    spec = resolve(str(model.parent))
    assert (spec.group, spec.member, spec.target) == ("zoo-ppo", "seed0", str(model))
    # the zoo's model is scored behind its statistics, and refused without them: its
    # config.yml says it was trained with normalisation
    from fluidgrip_env.baselines.evaluate import make_env
    from fluidgrip_env.baselines.sb3_models import load_model

    # RL Zoo trains on the env itself: the reference mode, which no record of its says
    assert load_model(str(model), make_env(3), action_mode="reference")._norm
    pkl = model.parent / "FluidGrip-v4" / "vecnormalize.pkl"
    pkl.rename(pkl.with_suffix(".moved"))
    with pytest.raises(ValueError, match=r"trained with observation normalisation "
                                         r"\(FluidGrip-v4/config.yml\)"):
        load_model(str(model), make_env(3), action_mode="reference")


def synthetic(group, member, success, q_e):
    rec = {"scenario": 1, "is_success": success, "phases": [1, 3, 5] if success else [1],
           "q_e": q_e, "n_uv": 10, "n_up": 2.0, "dx_cm": 0.1, "dy_cm": 0.2, "return": 1.0}
    return flatten(rec, group, member, "heldout")


def test_aggregation_means_and_confidence_intervals():
    rows = []
    # three seeds with success rates 1.0, 0.5, 0.0 and mean Q_e 1, 2, 3
    for i, (succ, qe) in enumerate([([1, 1], [1, 1]), ([1, 0], [2, 2]), ([0, 0], [3, 3])]):
        for s, q in zip(succ, qe, strict=True):
            rows.append(synthetic("ppo", f"seed{i}", bool(s), q))
    # one scripted policy: CI across its episodes
    for s, q in [(1, 4.0), (1, 6.0), (0, 5.0), (1, 5.0)]:
        rows.append(synthetic("petri-net", "petri-net", bool(s), q))
    summ = {r["group"]: r for r in aggregate(rows)}
    ppo = summ["ppo"]
    assert ppo["members"] == 3 and ppo["episodes"] == 6
    assert ppo["success"] == pytest.approx(0.5) and ppo["q_e"] == pytest.approx(2.0)
    # t(0.975, 2) = 4.303; sd of (1, 2, 3) = 1 -> half width 4.303 / sqrt(3)
    assert ppo["q_e_ci"] == pytest.approx(4.3027 / np.sqrt(3), rel=1e-3)
    assert ppo["success_ci"] == pytest.approx(4.3027 * 0.5 / np.sqrt(3), rel=1e-3)
    pn = summ["petri-net"]
    assert pn["members"] == 1 and pn["success"] == pytest.approx(0.75)
    # across 4 episodes: sd of (4, 6, 5, 5) = 0.8165, t(0.975, 3) = 3.182
    assert pn["q_e_ci"] == pytest.approx(3.1824 * 0.8165 / 2, rel=1e-3)
    assert pn["phase2"] == 0.0 and pn["movement_cm"] == pytest.approx(0.3)


def test_benchmark_end_to_end_on_a_tiny_run(tmp_path):
    from fluidgrip_env.baselines.benchmark import run_benchmark

    run = tmp_path / "ppo_s0"
    assert main(["train", "--algo", "ppo", "--timesteps", "128", "--out", str(run),
                 "--no-progress"]) == 0
    out = tmp_path / "bench"
    summary = run_benchmark([str(run)], 2, str(out), workers=2, heldout_seed=5)
    groups = {(r["group"], r["set"]) for r in summary}
    assert groups == {(g, s) for g in ("petri-net", "no-coordination", "ppo")
                      for s in ("paper", "heldout")}
    for f in ("records.csv", "summary.csv", "summary.md", "paired.csv", "bars.png",
              "learning_curves.png"):
        assert (out / f).is_file()
    bench = json.loads((out / "benchmark.json").read_text())
    assert bench["heldout_seed"] == 5 and bench["env_id"] == fluidgrip_env.LATEST
    # every other policy against the Petri net on the same two held-out objects
    assert [(r["group"], r["objects"]) for r in bench["paired"]] == [("no-coordination", 2),
                                                                     ("ppo", 2)]
    assert "against the Petri net" in (out / "summary.md").read_text()
    pn = next(r for r in summary if r["group"] == "petri-net" and r["set"] == "paper")
    assert pn["episodes"] == 6 and pn["success"] == pytest.approx(5 / 6)  # all but scenario 2


def test_the_training_matrix_keeps_finished_runs_and_reruns_a_killed_one(tmp_path):
    from fluidgrip_env.baselines.matrix import matrix, run_matrix

    runs = matrix(["ppo"], ["reference", "residual"], [0], 64)
    assert [r["name"] for r in runs] == ["ppo-reference_s0", "ppo-residual_s0"]
    first = run_matrix(runs, str(tmp_path), log=lambda _: None)
    assert sorted(first["trained"]) == ["ppo-reference_s0", "ppo-residual_s0"]
    kept = tmp_path / "ppo-reference_s0" / "model.zip"
    stamp = kept.stat().st_mtime_ns
    # a run killed after it started: train.json as train() writes it first, without a wall time
    killed = tmp_path / "ppo-residual_s0" / "train.json"
    meta = json.loads(killed.read_text())
    killed.write_text(json.dumps({**meta, "wall_s": None}))
    second = run_matrix(runs, str(tmp_path), log=lambda _: None)
    assert second["finished"] == ["ppo-reference_s0"] and second["trained"] == ["ppo-residual_s0"]
    assert kept.stat().st_mtime_ns == stamp  # the finished run is not touched
    aside = tmp_path / "ppo-residual_s0.unfinished-1"
    assert second["set_aside"] == [str(aside)] and (aside / "train.json").is_file()
    assert json.loads((tmp_path / "ppo-residual_s0" / "train.json").read_text())["wall_s"] > 0
    assert run_matrix(runs, str(tmp_path), log=lambda _: None)["trained"] == []


def test_the_training_matrix_refuses_what_it_cannot_train(capsys):
    from fluidgrip_env.baselines.matrix import matrix

    assert [r["name"] for r in matrix(["sac"], ["phase", "residual"], [1], 10)] == [
        "sac-residual_s1"]  # phases are discrete actions: PPO only
    for args in ((["a2c"], ["reference"], [0]), (["ppo"], ["wrong"], [0]),
                 (["ppo"], ["reference"], [0, 0])):
        with pytest.raises(ValueError, match="--algos|--modes|--seeds"):
            matrix(*args, 10)
    # 0 steps only with --dagger (the clones alone): one line naming the range, nothing made
    assert main(["train-matrix", "--algos", "ppo", "--timesteps", "0", "--out", "x"]) == 2
    err = capsys.readouterr().err
    assert "--timesteps must be an integer in [1," in err and len(err.strip().splitlines()) == 1
    assert not os.path.exists("x")


def test_a_run_records_the_env_arguments_of_its_hyperparameters(tmp_path):
    # a run trained on other reward weights must say so (its returns are on another scale)
    import yaml

    root = Path(__file__).resolve().parents[1]
    hp = yaml.safe_load((root / "baselines" / "hyperparams" / "ppo.yml").read_text())
    hp["FluidGrip-v4"]["env_kwargs"] = {"reward_weights": {"movement": 3.0}}
    conf = tmp_path / "ppo.yml"
    conf.write_text(yaml.safe_dump(hp))
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out),
                 "--hyperparams", str(conf), "--no-progress"]) == 0
    meta = json.loads((out / "train.json").read_text())
    assert meta["env_kwargs"] == {"reward_weights": {"movement": 3.0}}


def test_a_model_copied_alone_keeps_its_action_mode(tmp_path, capsys):
    out = tmp_path / "residual"
    assert main(["train", "--algo", "ppo", "--action-mode", "residual", "--timesteps", "64",
                 "--out", str(out), "--no-progress"]) == 0
    alone = tmp_path / "elsewhere"
    alone.mkdir()
    (alone / "model.zip").write_bytes((out / "model.zip").read_bytes())
    capsys.readouterr()
    recs = []
    for path in (out / "model.zip", alone / "model.zip"):
        assert main(["evaluate", "--policy", str(path), "--scenario", "5", "--json"]) == 0
        recs.append(json.loads(capsys.readouterr().out.splitlines()[0]))
    # the run record inside the zip says "residual": the same episode from either place
    assert recs[0]["q_e"] == recs[1]["q_e"] and recs[0]["n_uv"] == recs[1]["n_uv"]
    assert main(["evaluate", "--policy", str(alone / "model.zip"), "--scenario", "5",
                 "--action-mode", "reference"]) == 2
    assert "was trained in the residual mode" in capsys.readouterr().err


def test_a_trained_folder_is_refused_unless_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    first = (out / "model.zip").read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "holds a run trained before" in err and "--overwrite" in err
    assert (out / "model.zip").read_bytes() == first
    (out / "notes.txt").write_text("mine")
    assert main([*argv, "--seed", "1", "--overwrite"]) == 0
    assert json.loads((out / "train.json").read_text())["seed"] == 1
    assert len(list((out / "tb").iterdir())) == 1  # one TensorBoard folder, the new run's
    assert (out / "notes.txt").read_text() == "mine"  # what the run did not write stays


def test_a_failed_train_leaves_no_empty_folder(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["train", "--algo", "sac", "--action-mode", "phase", "--timesteps", "10",
                 "--out", str(out), "--no-progress"]) == 2
    assert not out.exists()


def test_verbose_training_shows_sb3s_log_table(tmp_path, capsys):
    assert main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(tmp_path / "v"),
                 "--no-progress", "--verbose"]) == 0
    out = capsys.readouterr().out
    assert "time/" in out and "Eval num_timesteps=" in out  # the held-out evaluations too


def test_train_records_and_says_the_steps_that_ran(tmp_path, capsys):
    # 130 steps on 4 envs: rollouts of 4 x 32 steps, and SB3 finishes the one it is in
    assert main(["train", "--algo", "ppo", "--timesteps", "130", "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 0
    assert "for 256 steps (asked 130: whole rollouts of 4 envs x 32 steps)" in \
        capsys.readouterr().out
    meta = json.loads((tmp_path / "b" / "train.json").read_text())
    assert (meta["timesteps"], meta["timesteps_run"]) == (130, 256)


def test_the_help_says_which_algorithms_take_the_phase_mode(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "discrete actions: ppo and rppo only" in text and "PPO only" not in text


def test_the_matrix_refuses_a_run_trained_for_another_budget(tmp_path, capsys):
    from fluidgrip_env.baselines.matrix import matrix, run_matrix

    run_matrix(matrix(["ppo"], ["reference"], [0], 64), str(tmp_path), log=lambda m: None)
    before = (tmp_path / "ppo-reference_s0" / "model.zip").read_bytes()
    with pytest.raises(ValueError, match=r"trained otherwise \(timesteps 64, asked 128\).*"
                                         r"--retrain"):
        run_matrix(matrix(["ppo"], ["reference"], [0], 128), str(tmp_path), log=print)
    assert (tmp_path / "ppo-reference_s0" / "model.zip").read_bytes() == before
    done = run_matrix(matrix(["ppo"], ["reference"], [0], 128), str(tmp_path),
                      log=lambda m: None, retrain=True)
    assert done["trained"] == ["ppo-reference_s0"] and len(done["set_aside"]) == 1
    meta = json.loads((tmp_path / "ppo-reference_s0" / "train.json").read_text())
    assert meta["timesteps"] == 128


def test_the_training_matrix_runs_on_a_local_ray_and_matches_the_pool(tmp_path):
    """The 5-seed matrix's backend on Ray (issue 34), on a tiny budget: every run trains on its
    env id, and a run trained on Ray has the weights of the same run on the process pool."""
    import zipfile

    from fluidgrip_env.baselines.matrix import matrix, run_matrix

    runs = matrix(["ppo"], ["residual"], [0, 1], 64)
    on_ray = run_matrix(runs, str(tmp_path / "ray"), backend="ray", workers=2,
                        log=lambda _: None)
    assert sorted(on_ray["trained"]) == ["ppo-residual_s0", "ppo-residual_s1"]
    local = run_matrix(runs[:1], str(tmp_path / "local"), log=lambda _: None)
    assert local["trained"] == ["ppo-residual_s0"]
    for r in ("ray", "local"):
        meta = json.loads((tmp_path / r / "ppo-residual_s0" / "train.json").read_text())
        assert meta["env_id"] == fluidgrip_env.LATEST and meta["wall_s"] is not None

    def weights(r):
        with zipfile.ZipFile(tmp_path / r / "ppo-residual_s0" / "model.zip") as z:
            return z.read("policy.pth")

    assert weights("ray") == weights("local")  # same seed, same run, wherever it trains


def test_train_matrix_says_what_it_trains_and_each_run_as_it_ends(tmp_path, capsys):
    out = str(tmp_path / "m")
    assert main(["train-matrix", "--algos", "ppo", "--seeds", "0", "1", "--timesteps", "64",
                 "--out", out]) == 0
    lines = capsys.readouterr().out.splitlines()
    # off a terminal (no bar): a line as training starts, one as each run ends
    assert lines[0] == "training 2 runs (128 env-steps in all) on 1 worker; 0 finished, kept"
    assert [line.split(": ")[0] for line in lines[1:3]] == ["ppo-reference_s0", "ppo-reference_s1"]
    assert lines[1].endswith("(1 of 2)") and lines[2].endswith("(2 of 2)")
    assert main(["train-matrix", "--algos", "ppo", "--seeds", "0", "1", "--timesteps", "64",
                 "--out", out]) == 0
    assert capsys.readouterr().out.splitlines()[:2] == ["ppo-reference_s0: finished, kept",
                                                        "ppo-reference_s1: finished, kept"]


def test_a_run_goes_on_from_a_trained_agent_with_its_weights_and_statistics(tmp_path, capsys):
    """--trained-agent: the new run starts from the old run's weights (with a learning rate of
    1e-12 they stay where they were, to rounding) and its observation statistics, and refuses a
    run trained otherwise."""
    import io
    import zipfile

    import torch

    hp = tmp_path / "still.yml"
    hp.write_text(f"{fluidgrip_env.LATEST}:\n  n_envs: 2\n  policy: 'MlpPolicy'\n"
                  "  normalize: \"{'norm_obs': True, 'norm_reward': False}\"\n"
                  "  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
                  "  learning_rate: !!float 1e-12\n")
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["train", "--algo", "ppo", "--action-mode", "phase", "--timesteps", "64",
                 "--out", str(a), "--no-progress"]) == 0
    assert main(["train", "--algo", "ppo", "--action-mode", "phase", "--timesteps", "64",
                 "--seed", "1", "--out", str(b), "--no-progress", "--hyperparams", str(hp),
                 "--trained-agent", str(a)]) == 0

    def weights(run):
        with zipfile.ZipFile(run / "model.zip") as z:
            return torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu")

    wa, wb = weights(a), weights(b)
    # 2 updates of 64 samples at lr 1e-12 (Adam's step is at most lr per weight)
    assert max(float((wa[k] - wb[k]).abs().max()) for k in wa) < 1e-9
    meta = json.loads((b / "train.json").read_text())
    assert meta["trained_agent"] == {"path": str(a / "model.zip"), "timesteps": 64}
    # the statistics the new run starts from are the old run's final ones, counted as the 64
    # samples they were gathered over (not a fresh start that the first rollout would swamp)
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from fluidgrip_env.baselines.train import _start_from, _trained_agent, make_env

    start = _trained_agent(str(a), "ppo", "phase", fluidgrip_env.LATEST, 0.25, 1)
    venv = VecNormalize(make_vec_env(lambda: make_env({}, "phase"), n_envs=1))
    _start_from(PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu"), venv, start)
    old = json.loads((a / "vecnormalize.json").read_text())
    assert np.array_equal(venv.obs_rms.mean, old["mean"]) and venv.obs_rms.count == 64
    capsys.readouterr()
    assert main(["train", "--algo", "ppo", "--action-mode", "residual", "--timesteps", "64",
                 "--out", str(tmp_path / "c"), "--no-progress", "--trained-agent", str(a)]) == 2
    assert "was trained with action mode 'phase', this run asks 'residual'" in \
        capsys.readouterr().err
    wide = tmp_path / "wide.yml"
    wide.write_text(hp.read_text() + "  policy_kwargs: \"{'net_arch': [16]}\"\n")
    assert main(["train", "--algo", "ppo", "--action-mode", "phase", "--timesteps", "64",
                 "--out", str(tmp_path / "d"), "--no-progress", "--hyperparams", str(wide),
                 "--trained-agent", str(a)]) == 2
    assert "its network does not fit this run's policy" in capsys.readouterr().err
