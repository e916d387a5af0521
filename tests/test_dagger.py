"""DAgger from the Petri net (`fluidgrip train --dagger`): its parts, and a clone that agrees."""

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import fluidgrip_env  # noqa: F401,E402  (registers the env ids)
from fluidgrip_env.baselines.benchmark import run_group  # noqa: E402
from fluidgrip_env.baselines.cli import main  # noqa: E402
from fluidgrip_env.baselines.dagger import agreement_of, returns_to_go  # noqa: E402
from fluidgrip_env.policies import PetriNetPhases  # noqa: E402
from fluidgrip_env.policies.phase import PhaseActionWrapper  # noqa: E402


def test_returns_to_go_restart_at_every_episode_end():
    reward = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    done = np.array([[False, True], [True, False], [False, False]])
    g = returns_to_go(reward, done, 0.5)
    # column 0: an episode of 2 steps ends at t=1, the next one is cut at t=2
    np.testing.assert_array_equal(g[:, 0], [1.5, 1.0, 1.0])
    # column 1: an episode ends at t=0, the next one runs on and is cut after t=2
    np.testing.assert_array_equal(g[:, 1], [2.0, 3.0, 2.0])


def test_agreement_counts_whole_phase_vectors_and_scales_continuous_ones():
    label = np.array([[0, 2], [1, 1], [4, 4], [2, 0]])
    mine = np.array([[0, 2], [1, 0], [4, 4], [0, 0]])
    assert agreement_of(mine, label) == 0.5  # a sample agrees only where every finger does
    assert agreement_of(np.zeros((2, 3)), np.ones((2, 3))) == 0.5  # |diff| 1 of the range 2


def test_the_monitors_phase_in_the_observation_is_the_petri_nets():
    # what makes the phase mode easy to clone: along the Petri net's own episodes its phase is
    # the observation's phase block, sample by sample (the report of benchmarks/learned/v5)
    env = PhaseActionWrapper(gym.make("FluidGrip-v5", scenario="random"))
    expert = PetriNetPhases(env)
    u = env.unwrapped
    block = u.obs_slices["phase"]
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        while True:
            action, _ = expert.predict(obs)
            np.testing.assert_array_equal(np.rint(obs[block][u.part_fingers] * 4), action)
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break


@pytest.mark.slow
def test_a_dagger_clone_agrees_with_the_petri_net_and_is_its_first_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--action-mode", "phase", "--dagger", "1",
                 "--dagger-episodes", "8", "--timesteps", "0", "--n-envs", "2",
                 "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "train.json").read_text())
    assert run_group(meta) == "dagger-phase"  # no RL step: the benchmark names the clone so
    d = meta["dagger"]
    assert d["rounds"] == 1 and d["expert"] == "PetriNetPhases" and d["env_steps"] > 0
    # round 0 scores the untrained policy on the expert's states, round 1 the clone on its own:
    # the label is one feature of the observation (the test above), so a clone fitted to 8
    # episodes picks the expert's phases nearly everywhere; a random policy hits 1/25 per sample
    assert d["agreement"][0] < 0.5 and d["agreement"][1] >= 0.9
    assert (out / "checkpoints" / "model_0_steps.zip").is_file()
    assert (out / "checkpoints" / "model_vecnormalize_0_steps.json").is_file()
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(out / "model.zip"), "--policy", "petri-net",
                 "--scenario", "1", "--json"]) == 0
    clone, petri = (json.loads(line) for line in capsys.readouterr().out.splitlines()[:2])
    assert clone["is_success"] and clone["phases"] == [1, 3, 5]
    # the clone acted as the Petri net on every sample of scenario 1: the same criteria
    assert [clone[k] for k in ("q_e", "n_uv", "n_up")] == [petri[k] for k in ("q_e", "n_uv",
                                                                              "n_up")]


@pytest.mark.parametrize("args,message", [
    (["--action-mode", "residual", "--dagger", "1"], "--dagger needs --action-mode in"),
    (["--action-mode", "phase", "--dagger", "1", "--frame-stack", "2"],
     "--dagger needs --frame-stack 1"),
    (["--action-mode", "phase", "--dagger", "21"], "--dagger must be an integer in [0, 20]"),
    (["--action-mode", "phase", "--timesteps", "0"], "--timesteps must be an integer in [1,"),
])
def test_dagger_refuses_what_it_cannot_clone_in_one_line(tmp_path, capsys, args, message):
    out = tmp_path / "x"
    steps = [] if "--timesteps" in args else ["--timesteps", "8"]
    assert main(["train", "--algo", "ppo", *steps, "--out", str(out), "--no-progress",
                 *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # refused before anything was built


def test_the_hidden_blocks_probe_zeroes_those_blocks_and_nothing_else():
    import importlib.util

    mod = importlib.import_module("scripts.dagger_hidden")
    env = gym.make("FluidGrip-v5", scenario=5)
    sl = env.unwrapped.obs_slices
    hidden = mod.Hide(env, ["phase", "previous_action"])
    obs, _ = env.reset(seed=1)
    for _ in range(30):  # into phase 2 of scenario 5, where the phase block is not zero
        obs, *_ = env.step(np.full(env.action_space.shape, 0.5, np.float32))
    seen = hidden.observation(obs)
    keep = np.ones(obs.size, bool)
    for b in ("phase", "previous_action"):
        assert np.any(obs[sl[b]] != 0) and np.all(seen[sl[b]] == 0)
        keep[sl[b]] = False
    np.testing.assert_array_equal(seen[keep], obs[keep])


def test_the_matrix_names_dagger_runs_and_refuses_what_it_cannot_clone():
    from fluidgrip_env.baselines.matrix import matrix

    assert [r["name"] for r in matrix(["ppo"], ["phase"], [0, 1], 0, dagger=4)] == [
        "dagger-phase_s0", "dagger-phase_s1"]  # no RL step: the clone alone
    run = matrix(["ppo"], ["phase"], [2], 1000, dagger=4)[0]
    assert run["name"] == "ppo-phase-dagger_s2" and run["dagger"] == 4
    assert matrix(["ppo"], ["reference"], [0], 10)[0]["name"] == "ppo-reference_s0"
    with pytest.raises(ValueError, match="--dagger needs --action-mode in"):
        matrix(["ppo"], ["residual"], [0], 10, dagger=2)
    with pytest.raises(ValueError, match=r"--timesteps must be an integer in \[1,"):
        matrix(["ppo"], ["phase"], [0], 0)


def test_a_finished_run_cloned_otherwise_is_another_run(tmp_path):
    from fluidgrip_env.baselines.matrix import changed, matrix
    from fluidgrip_env.baselines.train import hyperparams_digest

    run = matrix(["ppo"], ["phase"], [0], 1000, dagger=4)[0]
    meta = {"timesteps": 1000, "frame_stack": 1, "env_id": fluidgrip_env.LATEST,
            "hyperparams_sha1": hyperparams_digest("ppo", None, "phase"),
            "dagger": {"rounds": 4}}
    (tmp_path / "train.json").write_text(json.dumps(meta))
    assert changed(str(tmp_path), run) is None
    assert changed(str(tmp_path), {**run, "dagger": 2}) == "dagger 4, asked 2"
    meta["dagger"] = None  # trained without DAgger
    (tmp_path / "train.json").write_text(json.dumps(meta))
    assert changed(str(tmp_path), run) == "dagger 0, asked 4"
