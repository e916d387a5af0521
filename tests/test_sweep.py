"""`fluidgrip sweep`: grids, backends (process pool and Ray), resuming, maps, scenario cells."""

import os

import numpy as np
import pytest

from fluidgrip_env.baselines.cli import main
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.sweep import Cell, load_maps, parse_axis, read_results, sweep
from fluidgrip_env.baselines.sweep_plots import write_maps

pytestmark = pytest.mark.slow  # sweeps in worker processes and on Ray

# 3 x 3 grid holding the Table II objects of scenarios 1, 3, 4 (x = 0) and 6 (2.25 cm at +0.25).
GRID = ["--radius-cm", "1.125,1.5,2.25", "--x-cm", "-0.25:0.25:3"]
SCENARIO_CELLS = {1: Cell(1.5, 0.0, 4.75, 1000.0), 3: Cell(2.25, 0.0, 4.75, 1000.0),
                  4: Cell(1.125, 0.0, 4.75, 1000.0), 6: Cell(2.25, 0.25, 4.75, 1000.0)}


def _sorted(rows):
    return sorted(rows, key=lambda r: (r["policy"], r["radius_cm"], r["x_cm"], r["y_cm"],
                                       r["stiffness"]))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(["sweep", *GRID, "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out, _sorted(read_results(os.path.join(out, "results.csv")))


def test_parse_axis_forms_and_errors():
    assert parse_axis("x_cm", "-1.0:1.0:5") == (-1.0, -0.5, 0.0, 0.5, 1.0)  # both ends included
    assert parse_axis("radius_cm", "1.5") == (1.5,)
    assert parse_axis("stiffness", "500,2000") == (500.0, 2000.0)
    with pytest.raises(ValueError, match=r"--radius-cm: every value must lie in \(0.0, 10.0\]"):
        parse_axis("radius_cm", "0:2:3")
    with pytest.raises(ValueError, match=r"--stiffness: every value must lie in \[10.0, 1"):
        parse_axis("stiffness", "5")
    with pytest.raises(ValueError, match="--x-cm: the number of points must be 1..10000"):
        parse_axis("x_cm", "-1:1:0")
    with pytest.raises(ValueError, match="--y-cm must be 'a:b:N'"):
        parse_axis("y_cm", "4:5")
    with pytest.raises(ValueError, match="--x-cm: values repeat"):
        parse_axis("x_cm", "0,0")


def test_local_sweep_covers_the_grid(local_run):
    out, rows = local_run
    assert len(rows) == 2 * 9
    assert {r["policy"] for r in rows} == {"petri-net", "no-coordination"}
    assert {(r["radius_cm"], r["x_cm"]) for r in rows} == {
        (r, x) for r in (1.125, 1.5, 2.25) for x in (-0.25, 0.0, 0.25)}
    assert all(r["status"] == "ok" and np.isfinite(r["q_e"]) for r in rows)


def test_cells_match_the_scenario_runs(local_run):
    """A cell holding a Table II object is that scenario: same episode, same figures."""
    _, rows = local_run
    by = {(r["policy"], Cell(r["radius_cm"], r["x_cm"], r["y_cm"], r["stiffness"])): r
          for r in rows}
    records = evaluate(["petri-net", "no-coordination"], list(SCENARIO_CELLS), seed=0)
    for rec in records:
        row = by[(rec["policy"], SCENARIO_CELLS[rec["scenario"]])]
        assert row["phases"] == " ".join(map(str, rec["phases"]))
        assert row["is_success"] == int(rec["is_success"])
        assert row["n_uv"] == rec["n_uv"] and row["n_up"] == rec["n_up"]
        # the CSV stores repr(float): exact round trip, so equality is the right test
        assert row["q_e"] == rec["q_e"] and row["dy_cm"] == rec["dy_cm"]


def test_off_grid_scenarios_2_and_5(tmp_path):
    axes2 = {"radius_cm": (1.5,), "x_cm": (-0.75,), "y_cm": (9.0,), "stiffness": (1000.0,)}
    axes5 = {"radius_cm": (1.275,), "x_cm": (-0.25,), "y_cm": (4.75,), "stiffness": (1000.0,)}
    sweep(["petri-net"], axes2, str(tmp_path), workers=1)
    sweep(["petri-net"], axes5, str(tmp_path), workers=1)  # grows the same results file
    rows = {r["radius_cm"]: r for r in read_results(str(tmp_path / "results.csv"))}
    rec2, rec5 = evaluate(["petri-net"], [2, 5], seed=0)
    assert rows[1.5]["phases"] == "1" and rows[1.5]["phase3_not_reached"] == 1
    assert rows[1.5]["q_e"] == rec2["q_e"]
    assert rows[1.275]["phases"] == " ".join(map(str, rec5["phases"]))
    assert {1, 2, 3, 5} <= set(rec5["phases"])
    assert rows[1.275]["q_e"] == rec5["q_e"]


def test_ray_backend_gives_the_same_cells(local_run, tmp_path):
    _, rows = local_run
    out = tmp_path / "ray"
    assert main(["sweep", *GRID, "--out", str(out), "--backend", "ray", "--workers", "2",
                 "--no-progress"]) == 0
    ray_rows = _sorted(read_results(str(out / "results.csv")))
    assert len(ray_rows) == len(rows)
    for a, b in zip(rows, ray_rows, strict=True):
        assert a == b  # bit for bit: every float went through repr


def test_resume_runs_only_missing_cells(local_run, tmp_path):
    """A sweep that stopped after part of the grid: the rerun runs only the missing cells, and
    the store holds every cell once, bit-equal to a sweep in one go."""
    _, rows = local_run
    out = tmp_path / "resume"
    part = {"radius_cm": (1.125, 1.5), "x_cm": (-0.25, 0.0, 0.25), "y_cm": (4.75,),
            "stiffness": (1000.0,)}
    first = sweep(["petri-net", "no-coordination"], part, str(out), workers=1)
    assert first["ran"] == 12
    axes = {**part, "radius_cm": (1.125, 1.5, 2.25)}
    seen = []
    summary = sweep(["petri-net", "no-coordination"], axes, str(out), workers=1,
                    progress=lambda done, total: seen.append((done, total)))
    assert summary["skipped"] == 12 and summary["ran"] == 6
    assert seen[-1] == (6, 6)
    assert _sorted(read_results(str(out))) == rows
    assert _sorted(read_results(str(out / "results.csv"))) == rows  # the export, read strictly
    again = sweep(["petri-net", "no-coordination"], axes, str(out), workers=1)
    assert again["ran"] == 0 and again["skipped"] == 18
    assert len(read_results(str(out))) == 18


def test_other_seed_in_the_same_directory_is_refused(local_run, capsys):
    out, _ = local_run
    assert main(["sweep", *GRID, "--out", str(out), "--seed", "3", "--no-progress"]) == 2
    assert "seed=0" in capsys.readouterr().err


def test_overlapping_cells_are_marked_and_masked(tmp_path):
    axes = {"radius_cm": (1.5, 9.0), "x_cm": (0.0,), "y_cm": (4.75,), "stiffness": (1000.0,)}
    sweep(["petri-net"], axes, str(tmp_path), workers=1)
    rows = {r["radius_cm"]: r for r in read_results(str(tmp_path / "results.csv"))}
    assert rows[9.0]["status"] == "overlap" and rows[9.0]["q_e"] is None
    m = load_maps(list(rows.values()), axes)[("petri-net", 4.75, 1000.0)]
    assert m["overlap"][1, 0] == 1.0 and np.isnan(m["q_e"][1, 0])
    assert m["q_e"][0, 0] == rows[1.5]["q_e"]


def test_maps_hold_the_rows_and_the_difference(local_run):
    out, rows = local_run
    axes = {"radius_cm": (1.125, 1.5, 2.25), "x_cm": (-0.25, 0.0, 0.25)}
    maps = load_maps(rows, {**axes, "y_cm": (4.75,), "stiffness": (1000.0,)})
    lc, nc = maps[("petri-net", 4.75, 1000.0)], maps[("no-coordination", 4.75, 1000.0)]
    for r in rows:
        m = lc if r["policy"] == "petri-net" else nc
        i, j = axes["radius_cm"].index(r["radius_cm"]), axes["x_cm"].index(r["x_cm"])
        assert m["q_e"][i, j] == r["q_e"] and m["phases"][(i, j)] == r["phases"]
    # the fingers are mirror images: an object at -x gives the episode of +x mirrored; the
    # numbers differ by round-off only (1e-9 relative seen; 1e-6 leaves room, a flipped contact
    # decision would change Q_e by percent)
    for m in (lc, nc):
        np.testing.assert_allclose(m["q_e"][:, 0], m["q_e"][:, 2], rtol=1e-6)
        assert all(m["phases"][(i, 0)] == m["phases"][(i, 2)] for i in range(3))
    names = {os.path.basename(p) for p in write_maps(maps, str(out))}
    pngs = {"map_petri-net.png", "map_no-coordination.png",
            "diff_petri-net_minus_no-coordination.png"}
    assert names == pngs | {n[:-4] + ".pdf" for n in pngs}  # a vector PDF beside each PNG
    from matplotlib.image import imread

    img = imread(out / "diff_petri-net_minus_no-coordination.png")
    assert img.shape[1] > img.shape[0] > 100 and img[..., :3].std() > 0.05  # drawn, not blank


def test_bad_arguments_are_refused_with_their_names(tmp_path, capsys):
    assert main(["sweep", "--out", str(tmp_path), "--workers", "0", "--no-progress"]) == 2
    assert "--workers must be in 1..4096, got 0" in capsys.readouterr().err
    assert main(["sweep", "--out", str(tmp_path), "--policy", "nope.zip", "--no-progress"]) == 2
    assert "--policy 'nope.zip': no such file or folder" in capsys.readouterr().err
    assert main(["sweep", "--out", str(tmp_path), "--radius-cm", "0:1:3", "--no-progress"]) == 2
    assert "--radius-cm: every value must lie in" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's own choices check
        main(["sweep", "--out", str(tmp_path), "--backend", "dask"])
    assert "invalid choice: 'dask'" in capsys.readouterr().err


def test_an_interrupt_keeps_finished_cells_and_a_rerun_completes(tmp_path):
    """Ctrl-C mid-sweep, raised deterministically from the progress callback after the fourth
    task: the finished rows stay in the store and the export, the worker pool is gone, and the
    same sweep then runs only the rest, every cell once."""
    import multiprocessing

    out = tmp_path / "sw"
    axes = {"radius_cm": parse_axis("radius_cm", "0.8:2.6:6"),
            "x_cm": parse_axis("x_cm", "-1:1:6"), "y_cm": (4.75,), "stiffness": (1000.0,)}
    calls = []

    def interrupt(done, total):
        calls.append(done)
        if len(calls) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(["petri-net", "no-coordination"], axes, str(out), workers=2, chunk=3,
              progress=interrupt)
    assert not multiprocessing.active_children()  # the pool was terminated
    kept = read_results(str(out))
    assert len(kept) == calls[-1] == 12  # 4 tasks of 3 cells
    assert _sorted(read_results(str(out / "results.csv"))) == _sorted(kept)
    summary = sweep(["petri-net", "no-coordination"], axes, str(out), workers=2)
    assert summary["skipped"] == 12 and summary["ran"] == 2 * 36 - 12
    rows = read_results(str(out))
    keys = {(r["policy"], r["radius_cm"], r["x_cm"]) for r in rows}
    assert len(rows) == len(keys) == 2 * 36


def test_the_cli_answers_an_interrupt_with_130_and_a_hint(tmp_path, capsys, monkeypatch):
    import fluidgrip_env.baselines.sweep as sw

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sw, "sweep", interrupted)
    assert main(["sweep", "--out", str(tmp_path), "--no-progress"]) == 130
    assert "interrupted: finished cells are in" in capsys.readouterr().err


def test_two_models_with_one_file_name_get_two_maps(tmp_path):
    row = {"radius_cm": 1.5, "x_cm": 0.0, "y_cm": 4.75, "stiffness": 1000.0, "status": "ok",
           "phases": "1 3 5", "is_success": 1, "phase2": 0, "q_e": 1.0, "n_uv": 3,
           "movement_cm": 0.1}
    rows = [{**row, "policy": p} for p in ("a/ppo.zip", "b/ppo.zip", "runs/td3_s1/model.zip")]
    names = [os.path.basename(p) for p in write_maps(load_maps(rows), str(tmp_path))
             if p.endswith(".png")]
    assert names == ["map_ppo.png", "map_ppo_2.png", "map_td3_s1.png"]
