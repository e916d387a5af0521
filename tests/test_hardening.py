"""What an attacker or a careless user tried, each answered with one line, before any work and
without half-applied state."""

import re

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
    if argv[0] != "benchmark":
        pytest.importorskip("stable_baselines3")  # the rl extra: train's module imports SB3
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


@pytest.mark.parametrize("env_id", ["FluidGrip-v4", "FluidGrip-v7"])
def test_every_snapshot_along_episodes_passes_the_snapshot_check(env_id):
    # the consistency the check asks for is what every step keeps: the Petri net, the plan and
    # random references, with sensor noise, on random objects
    import gymnasium as gym

    from fluidgrip_env.baselines.evaluate import make_policy

    env = gym.make(env_id, sensor_noise=True)
    u = env.unwrapped
    checked = 0
    for ep, name in enumerate(["petri-net", "no-coordination", "random"]):
        obs, _ = env.reset(seed=50 + ep)
        u.core.check_state(u.core.get_state())
        env.action_space.seed(ep)
        policy = None if name == "random" else make_policy(name, env)
        done = False
        while not done:
            a = env.action_space.sample() if policy is None else policy.predict(obs)[0]
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
            u.core.check_state(u.core.get_state())
            checked += 1
    assert checked > 100


def _tampered(name):
    """A FluidGripEnv mid-grasp (S5, the Petri net, 40 samples) and its snapshot with `name`'s
    entry set as an attacker would set it."""
    from fluidgrip_env import FluidGripEnv
    from fluidgrip_env.baselines.evaluate import make_policy
    from fluidgrip_env.layout import STATE
    from fluidgrip_env.task import E_K, E_QE, E_RETURN

    env = FluidGripEnv(scenario=5)
    obs, _ = env.reset(seed=0)
    policy = make_policy("petri-net", env)
    for _ in range(40):
        obs, *_ = env.step(policy.predict(obs)[0])
    s = env.get_state()
    o = STATE.offsets(env.core.N)
    if name == "far":
        s["x"][o["ox"]] = 1e300
    elif name == "3 m":
        s["x"][o["ox"]] = 3.0
    elif name == "volume":
        s["x"][o["volume"]] = -1.0
    elif name == "qe":
        s["episode"][E_QE] = 1e300
    elif name == "return":
        s["episode"][E_RETURN] = 1e300
    elif name == "phase":
        s["monitor"]["phase"][:] = 5
        s["monitor"]["reached"] = [1]
        s["monitor"]["k_sp3"] = s["monitor"]["k_sp5"] = None
    elif name == "k0":
        s["episode"][E_K] = 0.0
    elif name == "plan":
        s["config"]["planned_object"] = s["object"]
    elif name in ("detection", "sensor_noise", "detector_model_error"):
        s["config"][name] = {"detection": "ideal", "sensor_noise": (1e-3, 200.0),
                             "detector_model_error": 0.1}[name]
    return env, s


@pytest.mark.parametrize("name,match", [
    ("far", r"object position 1e\+300 m from the origin passes its bound 0.5 m"),
    ("3 m", r"object position 3 m from the origin passes its bound 0.5 m"),
    ("volume", r"chamber fluid volume -1 m³ is below 0"),
    ("qe", r"state\['episode'\]\[\d+\] = 1e\+300: no episode of 40 samples leaves it"),
    ("return", r"its return 1e\+300 lies outside"),
    ("phase", r"a finger in a phase it never reached"),
    ("k0", r"state\['history'\] holds rows past the episode's 0 samples"),
    ("plan", r"another planned_object than this one's"),
    ("detection", r"another detection than this one's"),
    ("sensor_noise", r"another sensor_noise than this one's"),
    ("detector_model_error", r"another detector_model_error than this one's"),
])
def test_a_tampered_snapshot_is_refused_and_changes_nothing(name, match):
    env, s = _tampered(name)
    before = env.get_state()
    with pytest.raises(ValueError, match=match):
        env.set_state(s)
    after = env.get_state()
    assert all(np.array_equal(before[k], after[k]) for k in ("x", "episode", "history", "cs"))


@pytest.mark.parametrize("argv", [
    ["sweep", "--backend", "ray", "--radius-cm", "1.5", "--x-cm", "0", "--y-cm", "4.75"],
    ["train-matrix", "--backend", "ray", "--algos", "ppo", "--modes", "reference",
     "--seeds", "1", "--timesteps", "64"],
])
def test_a_ray_address_where_nothing_listens_is_refused_at_once(argv, tmp_path, capsys,
                                                                 monkeypatch):
    import socket

    with socket.socket() as s:  # a port of this machine that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # never reached
    out = tmp_path / "out"
    assert main(argv + ["--address", f"127.0.0.1:{port}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: --address 127.0.0.1:{port}: no Ray cluster answers there "
                   "(Connection refused)\n")
    assert not out.exists()
    assert main(argv + ["--address", "head", "--out", str(out)]) == 2
    assert "must be host:port (port 1-65535), ray://host:port or auto" in capsys.readouterr().err


@pytest.mark.parametrize("entry,match", [
    ({"batch_size": 0}, r"batch_size must be an integer in 1\.\.1048576, got 0"),
    ({"n_steps": -1}, r"n_steps must be an integer in 1\.\.1048576, got -1"),
    ({"foo": 1}, r"unknown key 'foo' for PPO; accepted: "),
    ({"learning_rate": "fast"}, r"learning_rate must be a number in \[1e-12, 1\], got 'fast'"),
    ({"env_kwargs": {"foo": 1}}, r"env_kwargs 'foo' is no argument of FluidGripEnv"),
    ({"policy_kwargs": "{'activation_fn': 'softplus'}"},
     r"policy_kwargs activation_fn must be one of tanh, relu"),
    ({"policy_kwargs": {"net_arch": [100000, 100000]}},
     r"policy_kwargs net_arch must list at most 16 layer widths in 1\.\.4096"),
    ({"policy_kwargs": {"net_arch": [4096] * 8}}, r"net_arch declares ~\d+ weights; at most"),
    ({"normalize": "{'norm_obs': maybe}"}, r"normalize must be true, false or a mapping"),
    ({"noise_type": "ornstein-uhlenbeck"}, r"noise_type must be 'normal'"),
])
def test_a_bad_hyperparameter_is_refused_in_one_line_before_anything_is_built(
        entry, match, tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    import yaml

    import fluidgrip_env.baselines.train as tr

    table = {"FluidGrip-v7": {"n_envs": 1, "n_steps": 64, "batch_size": 64, **entry}}
    path = tmp_path / "hp.yml"
    path.write_text(yaml.safe_dump(table))
    monkeypatch.setattr(tr, "make_env", lambda *a, **k: pytest.fail("an env was built"))
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--timesteps", "64", "--no-progress",
                 "--hyperparams", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --hyperparams {path}: ") and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert not out.exists()


def test_activation_names_in_policy_kwargs_become_torch_classes():
    nn = pytest.importorskip("torch.nn")

    from fluidgrip_env.baselines.hyperparam_check import policy_kwargs_of

    for name in ("tanh", "Tanh", "nn.Tanh"):
        assert policy_kwargs_of({"activation_fn": name}, "PPO", "f")["activation_fn"] is nn.Tanh


def test_stdout_closed_is_said_in_one_line_before_any_work():
    import os
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "fluidgrip_env.baselines.cli", "evaluate",
                           "--scenario", "1"], stderr=subprocess.PIPE, text=True, timeout=120,
                          preexec_fn=lambda: os.close(1))
    assert proc.returncode == 2
    assert proc.stderr == ("error: standard output is closed; fluidgrip prints its results "
                           "there (redirect it to a file or to /dev/null)\n")


SWEEP = ["sweep", "--radius-cm", "1.5", "--x-cm", "0,0.2", "--policy", "petri-net",
         "--workers", "1", "--no-progress"]


def test_a_damaged_sweep_store_or_output_is_one_line(tmp_path, capsys, monkeypatch):
    import sqlite3

    from fluidgrip_env.baselines import results_store

    out = tmp_path / "sw"
    assert main(SWEEP + ["--out", str(out)]) == 0
    capsys.readouterr()
    # the export's place taken by a folder: named, nothing else lost
    (out / "results.csv").unlink()
    (out / "results.csv").mkdir()
    assert main(SWEEP + ["--out", str(out)]) == 1
    assert capsys.readouterr().err == (f"error: {out}/results.csv: cannot write the output "
                                       "(Is a directory)\n")
    (out / "results.csv").rmdir()
    # a full disk while rows are stored: the transaction rolls back, the rows before stay
    with results_store.ResultsStore(str(out)) as store:
        kept = store.rows()
    def full(self, rows):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(results_store.ResultsStore, "add", full)
    assert main(SWEEP[:2] + ["1.5,1.6"] + SWEEP[3:] + ["--out", str(out)]) == 1
    assert capsys.readouterr().err.endswith("cannot write the results (database or disk is "
                                            "full); what was stored before stays\n")
    monkeypatch.undo()
    with results_store.ResultsStore(str(out)) as store:
        assert store.rows() == kept
    # a damaged page: refused when the store opens, before any episode
    raw = bytearray((out / "results.sqlite").read_bytes())
    page = 4096  # SQLite's default page size; page 2 holds the first table's rows
    raw[page + 8:page + 600] = b"\xab" * 592
    (out / "results.sqlite").write_bytes(bytes(raw))
    assert main(SWEEP + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {out}/results.sqlite is not a readable results store "
                          "(damaged: ") and err.count("\n") == 1, err


def test_a_store_whose_spec_or_rows_no_sweep_writes_is_refused_by_name(tmp_path, capsys):
    import sqlite3

    out = tmp_path / "sw"
    assert main(SWEEP + ["--out", str(out)]) == 0
    capsys.readouterr()
    db = sqlite3.connect(out / "results.sqlite")
    with db:
        db.execute("UPDATE cells SET is_success = 7 WHERE rowid = 1")
    db.close()
    assert main(SWEEP + ["--out", str(out)]) == 2
    assert capsys.readouterr().err == (f"error: {out}/results.sqlite: row 1 ('petri-net'): row "
                                       "is_success must be 0 or 1, got 7\n")
    db = sqlite3.connect(out / "results.sqlite")
    with db:
        db.execute("UPDATE cells SET is_success = 1, n_uv = -3 WHERE rowid = 1")
        db.execute("UPDATE spec SET value = '{' WHERE key = 'seed'")
    db.close()
    assert main(SWEEP + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {out}/results.sqlite is not a readable results store (spec "
                          "entry 'seed' is not JSON (") and err.count("\n") == 1, err


def test_reset_options_must_be_a_mapping():
    import gymnasium as gym

    for env in (gym.make("FluidGrip-v7"), gym.make_vec("FluidGrip-v7", num_envs=2)):
        with pytest.raises(TypeError, match=r"options must be a dict such as \{'scenario': 3\} "
                                            r"or None, got 'scenario'"):
            env.reset(options="scenario")


@pytest.mark.parametrize("argv,message", [
    (["train-matrix", "--algos", "sac", "--modes", "phase", "--timesteps", "64"],
     "--algos sac x --modes phase x --seeds 0 1 2 is no run (the phase mode needs --algos ppo "
     "or rppo)"),
    (["evaluate", "--scenario", "3", "--radius-cm", "1.5", "--position-cm", "0", "4.7"],
     "--scenario 3 and a custom object (--radius-cm, --position-cm) exclude each other"),
    (["evaluate", "--vecnormalize", "stats.pkl"],
     "--vecnormalize is for a saved model (--policy PATH); every policy here is scripted"),
    (["sweep", "--action-mode", "phase"],
     "--action-mode is for a saved model (--policy PATH); every policy here is scripted"),
    (["evaluate", "--overwrite"], "--overwrite replaces figures of --plots DIR; no --plots given"),
])
def test_flags_that_would_change_nothing_are_refused(argv, message, tmp_path, capsys):
    if argv[0] != "evaluate":
        argv = argv + ["--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert capsys.readouterr().err == f"error: {message}\n"
    assert not (tmp_path / "out").exists()


def test_no_worker_process_without_a_task(tmp_path, capsys, monkeypatch):
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "get_context",
                        lambda *a: pytest.fail("a pool for one task"))
    # one cell of one policy: one task, whatever --workers asks
    assert main(["sweep", "--radius-cm", "1.5", "--x-cm", "0", "--policy", "petri-net",
                 "--workers", "8", "--no-progress", "--out", str(tmp_path)]) == 0


def test_two_runs_under_one_label_are_refused_and_scales_are_named_apart(tmp_path, capsys):
    import json
    import zipfile

    from fluidgrip_env.baselines.benchmark import run_group

    meta = {"algo": "ppo", "action_mode": "residual", "seed": 0, "env_id": "FluidGrip-v7"}
    assert run_group({**meta, "residual_scale": 0.25}) == "ppo-residual"
    assert run_group({**meta, "residual_scale": 0.1}) == "ppo-residual-r0.1"
    runs = []
    for name, steps in (("a", 20000), ("b", 5000)):  # one recipe and seed, two budgets
        d = tmp_path / name
        d.mkdir()
        (d / "train.json").write_text(json.dumps({**meta, "timesteps": steps,
                                                  "residual_scale": 0.25}))
        with zipfile.ZipFile(d / "model.zip", "w") as z:
            z.writestr("data", "{}")
        runs.append(str(d))
    out = tmp_path / "out"
    assert main(["benchmark", "--runs", *runs, "--heldout", "2", "--out", str(out)]) == 2
    assert capsys.readouterr().err == (f"error: --policy {runs[0]} and {runs[1]} are both "
                                       "ppo-residual seed0; benchmark them into different --out "
                                       "folders\n")
    assert not out.exists()  # refused before anything is made
