"""What a user meets on the command line and in the stores: no result overwritten or lost
without a word, errors in one line and in the flag's own units, help for every option."""

import errno
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from fluidgrip_env.baselines.cli import CLAIMS_FILE, WIDTH, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def test_the_version_and_help_for_every_option(capsys):
    from fluidgrip_env import __version__

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"fluidgrip {__version__}"
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, cmd in sub.choices.items():
        for action in cmd._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, (name, action.option_strings)


def test_random_objects_from_evaluate(capsys):
    assert main(["evaluate", "--scenario", "random", "--episodes", "2", "--seed", "7",
                 "--policy", "petri-net", "--json"]) == 0
    recs = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["scenario"] for r in recs] == ["random-7", "random-8"]
    assert recs[0]["object"] != recs[1]["object"]
    assert main(["evaluate", "--scenario", "3", "--episodes", "2"]) == 2
    assert "--episodes needs --scenario random" in capsys.readouterr().err


def test_tables_fit_100_columns_and_say_what_a_cell_holds(capsys):
    assert main(["evaluate", "--scenario", "all"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert max(len(line) for line in out) <= WIDTH
    table = out.index("Table III: with low-level coordination (petri-net)")
    legend = " ".join(out[:table])
    assert "xR, our ratio to the paper" in legend and "* marks an entry outside" in legend
    assert f"Claims ({CLAIMS_FILE})" in "\n".join(out) and (ROOT / CLAIMS_FILE).is_file()


@pytest.mark.parametrize("argv, match", [
    (["evaluate", "--radius-cm", "50", "--position-cm", "0", "5"],
     r"--radius-cm must be in \(0, 10\] cm, got 50"),
    (["evaluate", "--radius-cm", "1.5", "--position-cm", "0", "80"],
     r"--position-cm must be in \[-50, 50\] cm each, got 80"),
    (["benchmark", "--runs", "no/such/run", "--heldout", "1"], r"--policy 'no/such/run': no "
                                                                r"such file or folder"),
])
def test_errors_speak_the_units_and_words_of_the_flag(capsys, argv, match):
    import re

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and len(err.strip().splitlines()) == 1, err


def test_a_benchmark_writes_a_new_folder_and_overwrites_only_when_asked(tmp_path, capsys,
                                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    committed = tmp_path / "benchmarks" / "learned"
    committed.mkdir(parents=True)
    (committed / "summary.md").write_text("committed\n")
    assert main(["benchmark", "--heldout", "1"]) == 0
    (made,) = (tmp_path / "runs").iterdir()
    assert made.name.startswith("benchmark-") and (made / "benchmark.json").is_file()
    assert (committed / "summary.md").read_text() == "committed\n"  # untouched
    capsys.readouterr()
    assert main(["benchmark", "--heldout", "1", "--out", str(committed)]) == 2
    err = capsys.readouterr().err
    assert "holds the results of a benchmark (summary.md)" in err and "--overwrite" in err
    assert (committed / "summary.md").read_text() == "committed\n"
    assert main(["benchmark", "--heldout", "1", "--out", str(committed), "--overwrite"]) == 0
    assert (committed / "summary.md").read_text() != "committed\n"


def test_success_intervals_stay_within_0_and_1():
    from fluidgrip_env.baselines.benchmark import wilson

    # the Wilson score interval's textbook values (z = 1.96)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-5)
    lo, hi = wilson(8, 10)
    assert (lo, hi) == (pytest.approx(0.4902, abs=5e-5), pytest.approx(0.9433, abs=5e-5))
    for k in range(6):
        lo, hi = wilson(k, 5)
        assert 0.0 <= lo <= k / 5 <= hi <= 1.0


def test_the_bar_chart_leaves_out_an_empty_failed_panel(tmp_path):
    from fluidgrip_env.baselines.benchmark import aggregate, flatten, write_plots
    from fluidgrip_env.baselines.evaluate import evaluate

    rows = [flatten(r, r["policy"], r["policy"], "heldout")
            for r in evaluate(["petri-net", "no-coordination"], [1, 5])]
    shown = write_plots(aggregate(rows), [], str(tmp_path), rows)
    assert "failed" not in shown and "success" in shown
    assert (tmp_path / "bars.png").stat().st_size > 10_000


def test_a_figure_on_a_full_disk_leaves_the_old_file_and_no_part(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from fluidgrip_env.baselines.results_store import save_figure

    fig = Figure()
    fig.subplots().plot([0, 1])
    path = tmp_path / "fig.png"
    path.write_bytes(b"the old figure")

    def full(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full)
    with pytest.raises(OSError):
        save_figure(fig, str(path))
    assert path.read_bytes() == b"the old figure"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def _store(tmp_path):
    from fluidgrip_env.baselines.sweep import sweep

    axes = {"radius_cm": (1.5,), "x_cm": (0.0,), "y_cm": (4.75,), "stiffness": (1000.0,)}
    sweep(["petri-net"], axes, str(tmp_path), workers=1)
    return tmp_path / "results.sqlite"


@pytest.mark.parametrize("sql, match", [
    ("UPDATE cells SET radius_cm = 'abc'", r"row 1 \('petri-net'\): row radius_cm must be a "
                                           r"finite number, got 'abc'"),
    ("UPDATE cells SET q_e = NULL", r"row 1 \('petri-net'\): an 'ok' row needs a finite q_e, "
                                    r"got None"),
    ("UPDATE cells SET q_e = 'nan'", r"an 'ok' row needs a finite q_e, got 'nan'"),
    ("ALTER TABLE cells DROP COLUMN failure", r"lacks the columns \['failure'\]"),
])
def test_a_damaged_sweep_store_is_named_in_one_line_before_any_export(tmp_path, capsys, sql,
                                                                      match):
    import re

    from fluidgrip_env.baselines.sweep import read_results

    db = _store(tmp_path)
    con = sqlite3.connect(db)
    con.executescript(f"PRAGMA ignore_check_constraints = 1; {sql};")
    con.close()
    with pytest.raises(ValueError, match=match) as exc:
        read_results(str(tmp_path))
    assert str(db) in str(exc.value)
    before = (tmp_path / "results.csv").read_text()
    assert main(["sweep", "--radius-cm", "1.5", "--x-cm", "0", "--y-cm", "4.75",
                 "--stiffness", "1000", "--policy", "petri-net", "--out", str(tmp_path),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and len(err.strip().splitlines()) == 1, err
    assert (tmp_path / "results.csv").read_text() == before  # no export of the bad rows


def test_sweep_errors_start_on_a_line_of_their_own(tmp_path, capsys):
    (tmp_path / "results.csv").write_text("an earlier release's sweep\n")
    assert main(["sweep", "--out", str(tmp_path), "--radius-cm", "1.5", "--x-cm", "0",
                 "--y-cm", "4.75", "--stiffness", "1000"]) == 2
    err = capsys.readouterr().err
    # the progress bar draws with carriage returns: the error starts a line of its own
    assert any(line.startswith("error: --out") for line in err.split("\n")), repr(err)


def test_an_interrupt_while_the_package_imports_exits_130_quietly():
    # the interrupt lands in the import itself, as a Ctrl-C in the first second does
    code = ("import builtins, sys\n"
            "real = builtins.__import__\n"
            "def interrupted(name, *a, **k):\n"
            "    if name.startswith('fluidgrip_env'):\n"
            "        raise KeyboardInterrupt\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = interrupted\n"
            "import fluidgrip_cli\n"
            "sys.exit(fluidgrip_cli.main())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 130 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == "interrupted"


def test_the_console_script_enters_through_the_quiet_launcher():
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"fluidgrip": "fluidgrip_cli:main"}
    assert os.path.isfile(ROOT / "fluidgrip_cli.py")
