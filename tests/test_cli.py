"""The evaluation CLI, in-process and as the installed console script."""

import json
import shutil
import subprocess

import pytest

from fluidgrip_env.baselines.cli import main


def test_json_records_have_the_documented_keys(capsys):
    assert main(["evaluate", "--scenario", "5", "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["policy"] for r in lines] == ["petri-net", "no-coordination"]
    for r in lines:
        for k in ("policy", "scenario", "phases", "n_up", "n_uv", "dx_cm", "dy_cm", "q_e",
                  "push_impulse_ns", "is_success"):
            assert k in r
        assert r["scenario"] == 5


def test_table_shows_ours_beside_the_paper_and_verdicts(capsys):
    assert main(["evaluate", "--scenario", "1"]) == 0
    out = capsys.readouterr().out
    assert "Table III" in out and "Table IV" in out
    assert "/7.49" in out and "/8.61" in out  # the paper's Q_e for scenario 1
    assert "LC lowers Q_e" in out


def test_custom_object_and_plots(tmp_path, capsys):
    assert main(["evaluate", "--radius-cm", "1.8", "--position-cm", "0.1", "4.9",
                 "--policy", "petri-net", "--plots", str(tmp_path), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out.splitlines()[0])
    assert rec["scenario"] == "custom" and rec["object"]["radius"] == pytest.approx(0.018)
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["fig3_petri-net_scustom.png", "fig5_scenarios.png"]
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))
    assert sorted(p.name for p in tmp_path.glob("*.pdf")) == [n[:-4] + ".pdf" for n in pngs]
    from matplotlib.image import imread

    assert imread(tmp_path / "fig3_petri-net_scustom.png").shape[:2] == (1125, 1275)  # 150 dpi
    # one object, one panel: no blank panels
    assert imread(tmp_path / "fig5_scenarios.png").shape[:2] == (480, 495)
    # a second run into the same folder replaces nothing unless asked to
    stamp = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    argv = ["evaluate", "--scenario", "2", "--policy", "petri-net", "--plots", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --plots {tmp_path}: holds figures already (fig3_petri-net_")
    assert "pass --overwrite" in err and err.count("\n") == 1
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamp
    assert main(argv + ["--overwrite"]) == 0
    assert (tmp_path / "fig3_petri-net_s2.png").is_file()
    assert (tmp_path / "fig5_scenarios.png").stat().st_mtime_ns != stamp["fig5_scenarios.png"]


def test_the_trace_figure_explains_itself():
    from fluidgrip_env.baselines.evaluate import evaluate
    from fluidgrip_env.baselines.plots import PHASE_NAMES, trace_figure

    (rec,) = evaluate(["petri-net"], [5], keep_history=True)
    fig = trace_figure(rec)
    legends = " | ".join(t.get_text() for ax in fig.axes if ax.get_legend()
                         for t in ax.get_legend().get_texts())
    for text in ("thumb j1", "forefinger j2", "plan (phi_r, M_r)", "plant (phi, true M)",
                 "contact detected (C)", "true contact", *PHASE_NAMES):
        assert text in legends, text
    top = fig.axes[0]
    events = [t for t in top.texts if t.get_text().startswith("K_")]
    assert {t.get_text() for t in events} == {"K_PC", "K_SP3", "K_PDE", "K_SP5"}
    # above the data (axes coordinates > 1), and two labels that share a height are apart
    assert all(t.get_position()[1] > 1.0 for t in events)
    for a in events:
        for b in events:
            if a is not b and a.get_position()[1] == b.get_position()[1]:
                assert abs(a.get_position()[0] - b.get_position()[0]) >= 0.15
    labels = [t.get_text() for t in fig.axes[2].get_yticklabels()]
    assert labels == ["thumb", "forefinger"]


def test_bad_arguments_give_clear_errors(capsys, tmp_path):
    assert main(["evaluate", "--scenario", "9"]) == 2
    assert "--scenario must be 1-6" in capsys.readouterr().err
    assert main(["evaluate", "--policy", str(tmp_path / "missing.zip"), "--scenario", "1"]) == 2
    assert "no such file" in capsys.readouterr().err
    bogus = tmp_path / "model.zip"
    bogus.write_text("not a model")
    assert main(["evaluate", "--policy", str(bogus), "--scenario", "1"]) == 2
    assert "not a saved SB3 model" in capsys.readouterr().err


def test_console_script_runs():
    exe = shutil.which("fluidgrip")
    assert exe, "the fluidgrip console script is not installed"
    out = subprocess.run([exe, "evaluate", "--scenario", "2", "--json"], capture_output=True,
                         text=True, check=True).stdout
    recs = [json.loads(x) for x in out.splitlines()]
    assert all(r["phases"] == [1] for r in recs)


def test_random_objects_end_with_a_summary_and_no_paper_columns(capsys):
    from fluidgrip_env.baselines.benchmark import heldout_objects, wilson
    from fluidgrip_env.baselines.cli import format_tables
    from fluidgrip_env.baselines.evaluate import evaluate

    assert main(["evaluate", "--scenario", "random", "--episodes", "4"]) == 0
    out = capsys.readouterr().out
    assert "Table III" not in out and "ours/paper" not in out  # no paper entries for these
    assert "With low-level coordination (petri-net)" in out
    labels = [line.split()[0] for line in out.splitlines() if line.startswith("random-")]
    # one spelling in both tables: 4 objects x 2 policies x (the metrics row, the success row)
    assert sorted(labels) == sorted([f"random-{s}" for s in range(4)] * 4)
    # the summary is the records' own: the same objects as the command's (env seeds 0-3)
    policies = ["petri-net", "no-coordination"]
    records = evaluate(policies, heldout_objects(4, start=0), seed=0)
    for j, r in enumerate(records):
        r["scenario"] = f"random-{j // 2}"
    text = format_tables(records)
    for pol in policies:
        mine = [r for r in records if r["policy"] == pol]
        k = sum(bool(r["is_success"]) for r in mine)
        lo, hi = wilson(k, 4)
        q_e = sum(r["q_e"] for r in mine) / 4
        assert f"{pol}: success {k}/4 = {k / 4:.3f} [{lo:.3f}, {hi:.3f}] (Wilson 95 %); " \
               f"means Q_e {q_e:.2f}, " in text
        assert f"{pol}: success {k}/4" in out
