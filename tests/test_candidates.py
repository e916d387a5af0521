"""scripts/bench_candidates.py: candidates as GripperParams changes, scored per kind."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    return importlib.import_module("scripts.bench_candidates")


def test_the_committed_candidates_build():
    from fluidgrip_env.versions import with_changes

    for changes in json.loads((ROOT / "benchmarks" / "candidates" / "changes.json")
                              .read_text()).values():
        with_changes(changes)


@pytest.mark.parametrize("changes,arg", [({"v4": {"controller.nothing": 1.0}}, None),
                                         ({"v4": {}}, "--seeds=1")])
def test_bad_candidates_or_arguments_are_one_line_errors(tmp_path, capsys, changes, arg):
    f = tmp_path / "c.json"
    f.write_text(json.dumps(changes))
    argv = ["--candidates", str(f), "--out", str(tmp_path / "out")] + ([arg] if arg else [])
    assert _script().main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --") and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_the_ids_score_as_evaluate_counts_them(tmp_path, paper_runs):
    from fluidgrip_env.baselines.evaluate import evaluate
    from fluidgrip_env.metrics import paper_agreement, yardsticks

    f = tmp_path / "c.json"
    f.write_text(json.dumps({"hold": {"plan.hold": ["torque", "posture"]}}))
    out = tmp_path / "out"
    assert _script().main(["--candidates", str(f), "--seeds", "2", "--objects", "2",
                           "--true-plan-objects", "2", "--workers", "1", "--out", str(out)]) == 0
    got = json.loads((out / "candidates.json").read_text())["candidates"]
    assert list(got) == ["v4", "v5", "v6", "v7", "hold"]  # the registered ids first
    v4 = evaluate(["petri-net", "no-coordination"], range(1, 7), env_id="FluidGrip-v4")
    for r, recs in ((got["v4"], v4), (got["v7"], list(paper_runs.values()))):
        assert r["entries"] == paper_agreement(recs)[0]
        assert r["kinds"] == {k: list(v) for k, v in yardsticks(recs).kinds.items()}
    r = got["v4"]
    assert r["claims"] and len(r["noise"]["dq_mean"]) == 6
    # the true-plan success is the ceiling's privileged run on its first objects
    from fluidgrip_env.baselines.ceiling import true_plan_wins
    assert r["true_plan_success"] == np.mean(true_plan_wins([2000000, 2000001], "FluidGrip-v4"))
    assert (out / "candidates.md").read_text().startswith("Command: `")


def test_candidates_are_compared_with_mcnemar_on_the_same_objects():
    bc = _script()
    wins = {"a": {"wins": {"petri-net": [True, True, False, False, True]}},
            "b": {"wins": {"petri-net": [True, False, True, True, True]}}}
    r = bc.paired(wins)["b"]
    # discordant objects: 2 only b grasps, 1 only a grasps; exact two-sided p of 1 in 3
    assert (r["only"], r["only_reference"]) == (2, 1) and r["p"] == pytest.approx(1.0)
    # against another reference, and on the true-plan runs
    wins["a"]["true_plan_wins"] = [False] * 5
    wins["b"]["true_plan_wins"] = [True] * 5
    r = bc.paired(wins, "b", true_plan=True)
    assert list(bc.paired(wins, "b", true_plan=True)) == ["a"]
    assert (r["a"]["only"], r["a"]["only_reference"]) == (0, 5)


def _fit_yardsticks():
    return importlib.import_module("scripts.fit_yardsticks")


def test_the_yardstick_search_starts_from_v5_and_keeps_its_rk4_step():
    from fluidgrip_env.versions import PARAMS, with_changes

    fit = _fit_yardsticks()
    v5 = PARAMS["FluidGrip-v5"]
    # v5's own values at v5's sample time are v5, field for field (a factor of 1 on M_on)
    at_v5 = fit.Structure(v5.sim.sample_time)
    assert with_changes(fit.changes_of(fit.v5_values(), at_v5)) == v5
    slow = with_changes(fit.changes_of(fit.v5_values(), fit.Structure(0.1))).sim
    assert slow.sample_time / slow.substeps == v5.sim.sample_time / v5.sim.substeps
    # every searched range holds v5's value, so the search's first trial is v5 itself
    for (name, _, lo, hi, _, _) in fit.SPACE:
        assert lo <= fit.v5_values()[name] <= hi, name
    # with --pwm the shortest pulse is searched too, and v5's value of it (1) is v5's valves
    pwm = fit.Structure(v5.sim.sample_time, pwm=True)
    assert with_changes(fit.changes_of(fit.v5_values(pwm), pwm)) == v5
    pwm = fit.Structure(0.1, pwm=True)
    v6 = with_changes(fit.changes_of(fit.v6_values(pwm), pwm))
    assert v6.controller.valve_min_duty == 1.0
    assert v6.controller.position_flow_gain == PARAMS["FluidGrip-v6"].controller.position_flow_gain


def test_the_free_loop_search_starts_from_v6_and_packs_as_v6():
    import numpy as np

    from fluidgrip_env.plant.packing import pack
    from fluidgrip_env.versions import PARAMS, with_changes

    fit = _fit_yardsticks()
    v6 = PARAMS["FluidGrip-v6"]
    for st in (fit.Structure(0.1, free=True), fit.Structure(0.1, free=True, around=0.2),
               fit.Structure(0.1, hold="torque", free=True)):
        values = fit.v6_values(st)
        # v6's values lie in every range searched (narrowed ones too): the first trials are v6
        assert all(lo <= values[n] <= hi for n, _, lo, hi, _, _ in st.space), st
        p = with_changes(fit.changes_of(values, st))
        if st.hold == "v5":  # the free loop's own values at v6's: v6's kernel tables (the
            # tolerances pass through degrees and back: a few ulps)
            grasp = np.full(v6.n_joints, 0.05)
            assert np.allclose(pack(p, grasp).scalar, pack(v6, grasp).scalar, rtol=1e-12, atol=0)


@pytest.mark.parametrize("arg", ["--sample-time=0.5", "--trials=-1", "--objects=0",
                                 "--hold=torque,grip", "--min-duty=2", "--around=1"])
def test_the_yardstick_search_refuses_bad_arguments_in_one_line(tmp_path, capsys, arg,
                                                                 monkeypatch):
    monkeypatch.setattr(sys, "argv", ["fit_yardsticks.py", arg, "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit) as e:
        _fit_yardsticks().main()
    msg = str(e.value)
    assert msg.startswith("error: --") and "\n" not in msg
    assert not (tmp_path / "o").exists()


def test_the_yardstick_search_runs_its_trials_and_resumes(tmp_path, monkeypatch):
    optuna = pytest.importorskip("optuna")

    monkeypatch.syspath_prepend(str(ROOT / "scripts"))  # the spawned workers import the script
    fit = _fit_yardsticks()
    journal = tmp_path / "j.log"
    for trials in (2, 3):  # the second call runs only the one trial the journal lacks
        monkeypatch.setattr(sys, "argv", [
            "fit_yardsticks.py", "--trials", str(trials), "--workers", "2", "--objects", "1",
            "--noise-seeds", "2", "--storage", str(journal), "--out", str(tmp_path / "o")])
        fit.main()
        study = fit._study(str(journal), fit.Structure(0.1), 0)
        assert len(study.trials) == trials
        assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    # the first trial is v5 itself, as enqueued
    assert study.trials[0].params == pytest.approx(fit.v5_values())
    assert (tmp_path / "o" / "fit_yardsticks_ta100ms.md").is_file()


def test_a_failed_search_worker_is_an_error():
    optuna = pytest.importorskip("optuna")

    from fluidgrip_env.baselines.trials import run_remaining

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with pytest.raises(RuntimeError, match=r"1 of 1 search workers failed \(exit codes \[3\]\)"):
        run_remaining(optuna.create_study(), 2, 1, sys.exit, lambda i, n: (3,))


def test_a_stopped_search_stops_its_workers(tmp_path):
    """SIGTERM to the search's process ends its workers with it (left running, they would go
    on writing trials into the journal)."""
    pytest.importorskip("optuna")
    import os
    import signal
    import subprocess
    import time

    (tmp_path / "sleeper.py").write_text(
        "import os, pathlib, time\n"
        "def work(folder, i, n):\n"
        "    pathlib.Path(folder, f'{os.getpid()}.pid').write_text('')\n"
        "    time.sleep(600)\n")
    code = ("import sys, optuna, sleeper\n"
            "from fluidgrip_env.baselines.trials import run_remaining\n"
            f"run_remaining(optuna.create_study(), 2, 2, sleeper.work, "
            f"lambda i, n: ({str(tmp_path)!r}, i, n))\n")
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path,
                              env={**os.environ, "PYTHONPATH": str(tmp_path)},
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120  # a bound on the workers' start, not a measured time
    while len(list(tmp_path.glob("*.pid"))) < 2:
        assert parent.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    parent.send_signal(signal.SIGTERM)
    err = parent.communicate(timeout=120)[1]
    assert parent.returncode == 1 and "stopped by signal" in err.strip().splitlines()[-1]
    for f in tmp_path.glob("*.pid"):  # the parent joined them before it exited
        with pytest.raises(ProcessLookupError):
            os.kill(int(f.stem), 0)
