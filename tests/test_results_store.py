"""The sweep's results store: one writer per directory, one row per cell, corruption named."""

import json
import math
import os
import subprocess
import sys

import pytest

import fluidgrip_env
from fluidgrip_env.baselines.cli import main
from fluidgrip_env.baselines.results_store import COLUMNS, ResultsStore, StoreBusyError, read_csv
from fluidgrip_env.baselines.sweep import read_results, sweep

pytestmark = pytest.mark.slow  # sweeps in subprocesses

AXES = {"radius_cm": (1.5,), "x_cm": (-0.25, 0.0), "y_cm": (4.75,), "stiffness": (1000.0,)}
GRID = ["--radius-cm", "1.5", "--x-cm=-0.25,0", "--no-progress", "--workers", "1"]


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    out = tmp_path_factory.mktemp("done")
    sweep(["petri-net"], AXES, str(out), workers=1)
    return out


def test_a_second_writer_is_refused_while_the_first_holds_the_directory(tmp_path, capsys):
    with ResultsStore(str(tmp_path), write=True):
        assert main(["sweep", *GRID, "--out", str(tmp_path)]) == 2
        assert "is being written by another sweep" in capsys.readouterr().err
        with pytest.raises(StoreBusyError):
            ResultsStore(str(tmp_path), write=True)
    # the lock goes with its holder
    assert main(["sweep", *GRID, "--out", str(tmp_path)]) == 0


def test_two_sweeps_started_together_leave_each_cell_once(tmp_path):
    """Whichever order they run in: each finishes or is refused with the message, and the
    store holds every cell of the grid exactly once."""
    out = tmp_path / "shared"
    cmd = [sys.executable, "-m", "fluidgrip_env.baselines.cli", "sweep", "--radius-cm", "1.2,1.5",
           "--x-cm=-0.5:0.5:3", "--out", str(out), "--workers", "1", "--no-progress"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    for code, err in results:
        assert code == 0 or (code == 2 and "is being written by another sweep" in err), err
    assert any(code == 0 for code, _ in results)
    rows = read_results(str(out))
    keys = [(r["policy"], r["radius_cm"], r["x_cm"]) for r in rows]
    assert len(keys) == len(set(keys)) == 2 * 2 * 3
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]


def test_a_damaged_database_is_named_not_replaced(tmp_path, capsys):
    (tmp_path / "results.sqlite").write_bytes(b"this is no database" * 100)
    assert main(["sweep", *GRID, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "results.sqlite is not a readable results store" in err and "\n" == err[-1]
    assert err.count("\n") == 1
    assert (tmp_path / "results.sqlite").read_bytes().startswith(b"this is no database")


def test_a_directory_of_an_earlier_release_is_refused(tmp_path, capsys):
    (tmp_path / "results.csv").write_text("policy,radius_cm\n")
    assert main(["sweep", *GRID, "--out", str(tmp_path)]) == 2
    assert "holds a sweep of an earlier release" in capsys.readouterr().err


def test_an_ok_row_without_finite_figures_is_refused(tmp_path):
    row = {"policy": "p", "radius_cm": 1.5, "x_cm": 0.0, "y_cm": 4.75, "stiffness": 1000.0,
           "status": "ok", "phases": "1 3 5", "is_success": 1, "phase2": 0,
           "phase3_not_reached": 0, "n_uv": 3, "n_up": 2.0, "q_e": math.nan, "dx_cm": 0.0,
           "dy_cm": 0.0, "movement_cm": 0.0, "push_impulse_ns": 0.0, "return": 1.0}
    with ResultsStore(str(tmp_path), write=True) as store:
        with pytest.raises(ValueError, match="an 'ok' row needs a finite q_e"):
            store.add([row])
        with pytest.raises(ValueError, match="an 'ok' row needs a finite n_uv"):
            store.add([{**row, "q_e": 1.0, "n_uv": None}])
        assert store.add([{**row, "q_e": 1.0}]) == 1
        assert store.add([{**row, "q_e": 1.0}]) == 0  # the same cell again: kept once
        assert len(store.rows()) == 1


def _lines(done):
    return (done / "results.csv").read_text().splitlines(keepends=True)


def _with(line: str, column: str, value: str) -> str:
    fields = line.rstrip("\n").split(",")
    fields[COLUMNS.index(column)] = value
    return ",".join(fields) + "\n"


@pytest.mark.parametrize("edit,match", [
    (lambda ls: ls + [ls[1]], r"results.csv:4: the cell of line 2 again"),
    (lambda ls: ls[:2] + ["garbage,line\n"] + ls[2:], r"results.csv:3: malformed row"),
    (lambda ls: ls[:2] + [ls[2].replace(",ok,", ",done,")], r"results.csv:3: malformed row"),
    (lambda ls: ls[:1] + [_with(ls[1], "q_e", "nan")], r"results.csv:2: malformed row"),
    (lambda ls: ls[:1] + [_with(ls[1], "n_uv", "")], r"results.csv:2: malformed row"),
    (lambda ls: ["policy,x\n"] + ls[1:], r"results.csv:1: the header must be"),
])
def test_every_kind_of_damage_to_the_csv_export_is_named_with_its_line(done, tmp_path, edit,
                                                                       match):
    path = tmp_path / "results.csv"
    path.write_text("".join(edit(_lines(done))))
    with pytest.raises(ValueError, match=match):
        read_csv(str(path))


def test_the_export_matches_the_store_and_the_spec_is_kept(done):
    assert tuple((done / "results.csv").read_text().splitlines()[0].split(",")) == COLUMNS
    assert read_csv(str(done / "results.csv")) == read_results(str(done))
    spec = json.loads((done / "sweep.json").read_text())
    assert spec["env_id"] == fluidgrip_env.LATEST and spec["seed"] == 0


def test_a_refused_grid_writes_nothing(done, capsys):
    before = {f: (done / f).read_bytes() for f in ("results.sqlite", "sweep.json",
                                                    "results.csv")}
    assert main(["sweep", "--radius-cm", "1:2:10000", "--x-cm=-1:1:10000", "--out", str(done),
                 "--no-progress"]) == 2
    assert "at most 1000000 a sweep" in capsys.readouterr().err
    assert main(["sweep", *GRID, "--seed", "3", "--out", str(done)]) == 2
    assert "seed=0" in capsys.readouterr().err
    assert before == {f: (done / f).read_bytes() for f in before}


def test_each_file_of_a_report_is_written_whole(tmp_path, monkeypatch):
    from fluidgrip_env.baselines import results_store as rs

    out = tmp_path / "new"  # made by the call
    rs.write_report(str(out), "bench", {"a": 1}, "text\n")
    assert json.loads((out / "bench.json").read_text()) == {"a": 1}
    assert (out / "bench.md").read_text() == "text\n"
    # the rename of a fully written file fails (a full disk, a stop): the old file stays, and
    # no temporary file is left beside it
    real = os.replace

    def failing(src, dst):
        if str(dst).endswith(".md"):
            raise OSError("No space left on device")
        real(src, dst)

    monkeypatch.setattr(rs.os, "replace", failing)
    with pytest.raises(OSError):
        rs.write_report(str(out), "bench", {"a": 2}, "other\n")
    assert (out / "bench.md").read_text() == "text\n"
    assert sorted(p.name for p in out.iterdir()) == ["bench.json", "bench.md"]
