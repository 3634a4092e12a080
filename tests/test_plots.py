"""Results collection, figures and tables from hand-written fixture CSVs (tests/fixtures/).

Expected numbers are computed by hand from the fixture files, never by the code under test.
"""
from __future__ import annotations

import ast
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reproduce.commands.plot import main as plot_command
from reproduce.figures import draw as plots
from reproduce.experiments import EXPERIMENTS
from reproduce.figures import aggregates, bars
from reproduce.figures.common import Options, PlotError
from reproduce.registry import RunSpec
from reproduce.results.collect import KEY_COLUMNS, VALUE_COLUMNS, ResultsError, collect, read_results

FIXTURES = Path(__file__).parent / "fixtures"
RESULTS = FIXTURES / "results"
RUNDIRS = FIXTURES / "rundirs"
ROOT = Path(__file__).parents[1]


def _std(*xs):
    m = sum(xs) / len(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


# ----- collection -------------------------------------------------------------------------------
RUNS = [RunSpec("moser", "cheetah_run", 0, "smoke"), RunSpec("moser", "cheetah_run", 1, "smoke"),
        RunSpec("moser", "cheetah_run", 0, "smoke", ("intrinsic.amim=0",), "-amim"),
        RunSpec("sugarl", "cheetah_run", 0, "smoke"),
        RunSpec("sugarl", "cheetah_run", 1, "smoke"),   # eval.csv with a header only
        RunSpec("mb_free", "cheetah_run", 0, "smoke")]  # no run directory yet


def test_collect_writes_tidy_long_csv(tmp_path, capsys):
    path = collect("fig3", RUNS, root=str(RUNDIRS), out=str(tmp_path))
    assert path == tmp_path / "fig3.csv"
    tidy = pd.read_csv(path, keep_default_na=False, na_values=[""])
    assert list(tidy.columns) == KEY_COLUMNS + VALUE_COLUMNS["eval"]
    assert len(tidy) == 3 + 3 + 2 + 2  # rows of the four runs that have any
    assert [p.name for p in tmp_path.iterdir()] == ["fig3.csv"]  # no temporary file left behind
    amim = tidy[tidy["variant"] == "-amim"]
    assert set(amim["label"]) == {"w/o AMIM"} and list(amim["return"]) == [1, 20]
    moser1 = tidy[(tidy["method"] == "moser") & (tidy["seed"] == 1) & (tidy["variant"].isna())]
    assert list(moser1["step"]) == [0, 500, 1000] and moser1["final_camera_el"].iloc[-1] == -50
    assert set(tidy["label"]) == {"MOSER", "w/o AMIM", "SUGARL"} and set(tidy["experiment"]) == {"fig3"}
    assert tidy.loc[tidy["method"] == "sugarl", "camera_d"].isna().all()  # fixed camera: empty
    err = capsys.readouterr().err
    assert "skipped 2 run(s)" in err and "mb_free" in err and "sugarl/cheetah_run/smoke/default/seed1" in err


def test_collect_train_source_keeps_its_columns(tmp_path):
    tidy = pd.read_csv(collect("alpha", RUNS[:1], root=str(RUNDIRS), out=str(tmp_path)))
    assert list(tidy.columns) == KEY_COLUMNS + VALUE_COLUMNS["train"]
    assert list(tidy["sensor_alpha"]) == [0.1, 0.09] and list(tidy["r_frm"].fillna(-1)) == [-1, 0.75]


def test_kept_columns_are_the_trainers():
    """VALUE_COLUMNS must stay a subset of the CSV columns of harness.trainer and of the MOSER and
    SUGARL agents' declared metrics, which the train source reads (read without importing torch)."""
    sugarl = ast.parse((ROOT / "baselines" / "sugarl.py").read_text())
    sugarl_metrics = {e.value for node in ast.walk(sugarl) if isinstance(node, ast.Assign)
                      for t in node.targets if isinstance(t, ast.Name) and t.id == "metrics"
                      for e in getattr(node.value, "elts", ()) if isinstance(e, ast.Constant)}
    assert {"inverse_loss", "motor_action_var"} <= sugarl_metrics
    found = {}
    for path in (ROOT / "harness" / "trainer.py", ROOT / "moser" / "agent.py"):
        tree = ast.parse(path.read_text())
        found.update({t.id: ast.literal_eval(node.value) for node in tree.body if isinstance(node, ast.Assign)
                      for t in node.targets if isinstance(t, ast.Name) and t.id in
                      ("TRAIN_COLUMNS", "EVAL_COLUMNS", "MODEL_METRICS", "SENSORY_METRICS")})
    assert set(VALUE_COLUMNS["eval"]) <= set(found["EVAL_COLUMNS"])
    assert set(VALUE_COLUMNS["train"]) <= set(found["TRAIN_COLUMNS"]) | set(found["SENSORY_METRICS"]) | sugarl_metrics


@pytest.mark.parametrize("text, words", [
    ('step,return\n0,"unclosed\n1,2,3,4\n', ["not a readable CSV"]),
    ("step,reward\n0,1\n", ["lacks the column", "return"]),
    ("step,return\n0,abc\n", ["non-number", "'abc'", "row 1"]),
])
def test_malformed_run_csv_names_the_file(tmp_path, text, words, capsys):
    """A run CSV that cannot be read is named with what is wrong; the other runs are collected (and,
    with no earlier results file, the broken run has no rows to keep)."""
    import pandas as pd

    shutil.copytree(RUNDIRS, tmp_path / "rundirs")
    bad = tmp_path / "rundirs/moser/cheetah_run/smoke/default/seed1/eval.csv"
    bad.write_text(text)
    path = collect("fig3", RUNS, root=str(tmp_path / "rundirs"), out=str(tmp_path / "out"))
    err = capsys.readouterr().err
    assert str(bad) in err and all(w in err for w in words), err
    tidy = pd.read_csv(path)
    broken = (tidy["method"] == "moser") & (tidy["task"] == "cheetah_run") & (tidy["seed"] == 1)
    assert not broken.any() and len(tidy) > 0


# ----- every experiment drawn, without torch ----------------------------------------------------
def test_every_experiment_has_a_drawer(tmp_path):
    """Every experiment of trainer runs is drawn from its CSV by its drawer; one with hooks of its own
    (Fig. 1) by its hooks, from its own CSV."""
    from reproduce.hooks import Request, hooks_of
    from reproduce.results.collect import MissingResultsError

    own = {name for name, e in EXPERIMENTS.items() if e.hooks}
    assert own == {"fig1"} and set(plots.drawers()) == set(EXPERIMENTS) - own
    with pytest.raises(PlotError, match="no figure or table is drawn for experiment 'fig1'"):
        plots.draw("fig1", pd.DataFrame())
    with pytest.raises(MissingResultsError, match="`reproduce fig1` creates it"):
        hooks_of("fig1").draw("fig1", Request(results=str(tmp_path)))


def test_plot_every_experiment_from_csv_alone(tmp_path):
    """`reproduce plot NAME` for every experiment in one fresh interpreter, which must end with
    neither torch nor dm_control (nor mujoco) imported."""
    args = ["--from", str(RESULTS), "--out", str(tmp_path), "--reps", "50"]
    code = (f"import sys, reproduce.cli\n"
            f"from reproduce.commands.plot import main as plot_command\nfrom reproduce.figures import draw as plots\n"
            f"for name in {sorted(plots.drawers())!r}:\n"
            f"    assert plot_command([name, *{args!r}]) == 0, name\n"
            f"bad = [m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules]\n"
            f"assert not bad, bad\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    figures = ["fig3", "fig4", "fig5a", "fig5b", "fig6", "fig6_training", "fig7", "alpha", "intrinsic"]
    for name in figures:
        for suffix in (".png", ".pdf"):
            assert (tmp_path / f"{name}{suffix}").stat().st_size > 5000, name + suffix
        import matplotlib.image

        pixels = matplotlib.image.imread(tmp_path / f"{name}.png")
        assert pixels.shape[0] > 250 and pixels.shape[1] > 500 and pixels.std() > 0.05, name
    for name in ("table1", "table2", "fig4", "fig6"):
        assert (tmp_path / f"{name}.md").read_text().count("|") > 10 and (tmp_path / f"{name}.csv").exists()
    assert "| MOSER |" in done.stdout  # table1 and table2 are printed


# ----- tables: hand-computed mean ± std ---------------------------------------------------------
def test_table1_numbers_beside_the_papers(tmp_path, capsys):
    frame = plots.load_frame("table1", RESULTS)  # no table1.csv: fig3.csv + fig4.csv
    plots.draw("table1", frame, tmp_path)
    tidy = pd.read_csv(tmp_path / "table1.csv").set_index(["method", "task"])
    expected = {  # final (step 1000) returns of the fixture rows, per seed
        ("MOSER", "cheetah_run"): (300, 340), ("SUGARL", "walker_walk"): (400, 300),
        ("MOSER", "reacher_easy"): (700, 900),
        ("MOSER", "jaco_arm"): ((20 + 30 + 40 + 50) / 4, (10 + 20 + 30 + 40) / 4),  # per seed: mean of 4 tasks
        ("MB-multiview", "jaco_arm"): ((5 + 10 + 5 + 10) / 4, (8 + 4 + 6 + 2) / 4)}
    for key, seeds in expected.items():
        row = tidy.loc[key]
        assert row["ours_mean"] == pytest.approx(sum(seeds) / 2) and row["ours_std"] == pytest.approx(_std(*seeds))
        assert row["ours_seeds"] == 2
    assert tidy.loc[("MOSER", "cheetah_run"), "paper_mean"] == 537 and tidy.loc[("MOSER", "jaco_arm"), "paper_std"] == 12
    assert np.isnan(tidy.loc[("MF-joint", "cheetah_run"), "ours_mean"])  # not run: row kept, paper shown
    md = (tmp_path / "table1.md").read_text()
    assert "| MOSER | 320 ± 28 | 537 ± 64 | 510 ± 14 | 757 ± 85 |" in md
    assert "| 30.0 ± 7.1 | 25 ± 12 |" in md and "| MF-joint | – | 23 ± 30 |" in md
    assert "| MOSER | 320 ± 28 |" in capsys.readouterr().out  # printed too


def test_table1_jaco_column_needs_all_four_reach_tasks(tmp_path):
    frame = plots.load_frame("table1", RESULTS)
    gone = (frame["method"] == "moser") & (frame["seed"] == 1) & (frame["task"] == "jaco_reach_top_left")
    plots.draw("table1", frame[~gone], tmp_path, Options(quiet=True))
    row = pd.read_csv(tmp_path / "table1.csv").set_index(["method", "task"]).loc[("MOSER", "jaco_arm")]
    assert row["ours_seeds"] == 1 and row["ours_mean"] == pytest.approx((20 + 30 + 40 + 50) / 4)


def test_table2_from_fig5a(tmp_path):
    plots.draw("table2", plots.load_frame("table2", RESULTS), tmp_path, Options(quiet=True))
    tidy = pd.read_csv(tmp_path / "table2.csv").set_index(["method", "task"])
    assert tidy.loc[("w/o AMIM", "walker_walk"), "ours_mean"] == pytest.approx((450 + 490) / 2)
    assert tidy.loc[("w/o AMIM", "walker_walk"), "ours_std"] == pytest.approx(_std(450, 490))
    assert tidy.loc[("w/o AMIM", "walker_walk"), "paper_mean"] == 715
    assert tidy.loc[("w/o VWM", "cheetah_run"), "ours_seeds"] == 0


# ----- rliable aggregates -----------------------------------------------------------------------
@pytest.mark.parametrize("name, variant_label", [("precision", "MOSER (fp32)"), ("camera_variants", "MOSER (dmin1-scale)"),
                                                    ("fixed_camera", "DreamerV2")])
def test_harness_comparison_final_returns(tmp_path, name, variant_label):
    paths = plots.draw(name, plots.load_frame(name, RESULTS), tmp_path, Options(quiet=True))
    assert (tmp_path / f"{name}.png").exists() and len(paths) == 4
    tidy = pd.read_csv(tmp_path / f"{name}.csv").set_index("label")
    # By hand from the fixture: step-1000 returns 100, 120 (default) and 110, 130 (variant).
    assert tidy.loc["MOSER", "final_mean"] == pytest.approx(110)
    assert tidy.loc["MOSER", "final_std"] == pytest.approx(20 / 2 ** 0.5)
    assert tidy.loc[variant_label, "final_mean"] == pytest.approx(120) and tidy.loc[variant_label, "seeds"] == 2
    assert tidy.loc[variant_label, "per_seed"] == "0:110.0 1:130.0"
    assert "| MOSER | Walker Walk | 110 ± 14 | 2 |" in (tmp_path / f"{name}.md").read_text()
    # An unfinished seed (collected with --collect-only): its final value says where it stopped.
    frame = plots.load_frame(name, RESULTS)
    last = frame["step"].max()
    stopped_at = int(frame.loc[frame["step"] < last, "step"].max())  # the evaluation before the last
    short = (frame["label"] == variant_label) & (frame["seed"] == 1) & (frame["step"] == last)
    plots.draw(name, frame[~short], tmp_path, Options(quiet=True))
    per_seed = pd.read_csv(tmp_path / f"{name}.csv").set_index("label").loc[variant_label, "per_seed"]
    assert per_seed.startswith("0:110.0 1:") and per_seed.endswith(f"@{stopped_at:,}")
    # Tasks with different budgets: a run that reaches its own task's last step is finished.
    shorter = frame[frame["step"] < last].assign(task="cheetah_run")
    plots.draw(name, pd.concat([frame, shorter], ignore_index=True), tmp_path, Options(quiet=True))
    tidy = pd.read_csv(tmp_path / f"{name}.csv").set_index(["label", "task"])
    at_stop = shorter[(shorter["label"] == variant_label) & (shorter["step"] == stopped_at)].sort_values("seed")
    assert tidy.loc[(variant_label, "cheetah_run"), "per_seed"] == " ".join(
        f"{int(seed)}:{ret:.1f}" for seed, ret in zip(at_stop["seed"], at_stop["return"]))  # no "@step"
    assert tidy.loc[(variant_label, "walker_walk"), "per_seed"] == "0:110.0 1:130.0"


def test_rliable_ci_reproducible_and_brackets_the_point():
    frame = read_results(RESULTS / "fig4.csv", "fig4")
    scores, notes = aggregates.score_matrices(frame)
    assert notes == [] and scores["MOSER"].shape == (2, 4)
    assert scores["MOSER"][0] == pytest.approx(np.array([20, 30, 40, 50]) / 250)  # normalised by 250
    first = aggregates.interval_estimates(scores, reps=300)
    np.random.seed(12345)  # a different global state must not change the result
    second = aggregates.interval_estimates(scores, reps=300)
    pd.testing.assert_frame_equal(first, second)
    assert (first["ci_low"] <= first["point"] + 1e-12).all() and (first["point"] <= first["ci_high"] + 1e-12).all()
    assert (first["ci_high"] > first["ci_low"]).all()
    moser = first[first["label"] == "MOSER"].set_index("metric")["point"]
    # By hand: pooled MOSER scores 10,20,20,30,30,40,40,50 (/250): IQM = mean(20,30,30,40) = 30;
    # mean = 30; median of the task means (15,25,35,45) = 30; optimality gap = 1 - 30/250.
    assert moser.to_dict() == pytest.approx({"IQM": 0.12, "Mean": 0.12, "Median": 0.12, "Optimality Gap": 0.88})
    other = aggregates.interval_estimates(scores, reps=300, seed=1)
    assert not np.allclose(other["ci_low"], first["ci_low"])  # the seed is what fixes the CI


def test_fig4_reps_option(tmp_path):
    assert plot_command(["fig4", "--from", str(RESULTS / "fig4.csv"), "--out", str(tmp_path), "--reps", "40"]) == 0
    assert set(pd.read_csv(tmp_path / "fig4.csv")["reps"]) == {40}


# ----- helpers ----------------------------------------------------------------------------------
def test_fig7_checkpoints_and_values():
    frame = read_results(RESULTS / "fig7.csv", "fig7")
    assert bars.checkpoints(frame) == [250, 500, 1000]  # 20%, 50%, 100% of 1000, snapped to evaluations
    long = frame.assign(step=frame["step"] * 600)  # last step 600K: the paper's 100K/250K/500K
    assert bars.checkpoints(long) == [100_000, 250_000, 500_000]
    dense = pd.DataFrame({"method": "drq", "variant": "", "seed": 0, "step": range(0, 1001, 50)})
    assert bars.checkpoints(dense) == [200, 500, 1000]
    run = frame[(frame["method"] == "drq") & (frame["seed"] == 1)]
    assert bars.value_at(run, 600) == pytest.approx(60 * 500 / 1000 + 10)  # last evaluation at or before
    assert bars.value_at(run, 500) == pytest.approx(60 * 500 / 1000 + 10)
    assert np.isnan(bars.value_at(run, -1))


def test_curve_band_is_min_max_over_seeds():
    from reproduce.figures.common import plt
    from reproduce.figures.curves import draw_curves

    frame = read_results(RESULTS / "fig3.csv", "fig3")
    part = frame[(frame["task"] == "walker_walk") & (frame["method"] == "sugarl")]
    fig, ax = plt.subplots()
    draw_curves(ax, part, "return")
    line, band = ax.lines[0], ax.collections[0]
    assert list(line.get_ydata()) == pytest.approx([(0 + 5) / 2, (200 + 155) / 2, (400 + 300) / 2])
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(0) and ys.max() == pytest.approx(400) and line.get_label() == "SUGARL (n=2)"
    plt.close(fig)


def test_curve_is_dashed_where_only_some_seeds_have_values():
    """An unfinished seed: the solid mean stops at the last step every run has; a dashed line goes on."""
    from reproduce.figures.common import plt
    from reproduce.figures.curves import draw_curves

    rows = [{"experiment": "x", "method": "moser", "label": "MOSER", "variant": "", "task": "walker_walk",
             "profile": "small", "seed": seed, "step": step, "return": ret}
            for seed, curve in ((0, [10, 20, 30, 40]), (1, [30, 60])) for step, ret in zip((0, 10, 20, 30), curve)]
    fig, ax = plt.subplots()
    draw_curves(ax, pd.DataFrame(rows), "return")
    solid, dashed = ax.lines
    assert list(solid.get_xdata()) == [0, 10] and list(solid.get_ydata()) == pytest.approx([20, 40])
    assert solid.get_linestyle() == "-" and solid.get_label() == "MOSER (n=2; dashed: fewer)"
    assert dashed.get_linestyle() == "--" and list(dashed.get_ydata()) == pytest.approx([20, 40, 30, 40])
    assert dashed.get_label() == "_nolegend_" and dashed.get_color() == solid.get_color()
    plt.close(fig)


# ----- errors -----------------------------------------------------------------------------------
def test_clear_errors(tmp_path, capsys):
    assert plot_command(["fig99"]) == 2
    assert "valid: fig1, fig3, fig4" in capsys.readouterr().err
    assert plot_command(["fig3", "--from", str(tmp_path / "nope.csv")]) == 2
    err = capsys.readouterr().err
    assert "nope.csv does not exist" in err and "`reproduce fig3`" in err
    bad = tmp_path / "fig3.csv"
    bad.write_bytes(b'experiment,method\n"x,\x00\xff\n')
    assert plot_command(["fig3", "--from", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "`reproduce fig3`" in err
    bad.write_text("experiment,method,label,variant,task,seed,profile,step,return\n"
                   "fig3,moser,MOSER,,cheetah_run,0,smoke,ten,1\n")
    assert plot_command(["fig3", "--from", str(bad), "--out", str(tmp_path)]) == 2
    assert "column 'step' holds non-numbers" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.png"))


def test_an_unchanged_figure_is_byte_identical(tmp_path):
    """PDFs carry no creation date, so redrawing an unchanged figure rewrites the same bytes."""
    import time

    for name in ("a", "b"):
        assert plot_command(["fig3", "--from", str(RESULTS / "fig3.csv"), "--out", str(tmp_path / name)]) == 0
        time.sleep(1.1)  # a creation date would now differ
    for suffix in ("pdf", "png"):
        assert (tmp_path / "a" / f"fig3.{suffix}").read_bytes() == (tmp_path / "b" / f"fig3.{suffix}").read_bytes(), suffix


def test_a_results_csv_of_another_experiment_or_without_its_tasks_is_refused(tmp_path, capsys):
    assert plot_command(["fig3", "--from", str(RESULTS / "fig6.csv"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds results of fig6, not of fig3" in err and len(err.strip().splitlines()) == 1
    dmc_only = pd.read_csv(RESULTS / "fig3.csv").assign(experiment="fig4")  # a fig4 CSV with no Jaco rows
    dmc_only.to_csv(tmp_path / "fig4.csv", index=False)
    assert plot_command(["fig4", "--from", str(tmp_path / "fig4.csv"), "--out", str(tmp_path / "out")]) == 2
    assert "no rows on any task of fig4" in capsys.readouterr().err and not (tmp_path / "out" / "fig4.png").exists()


# ----- figures at the paper's layout (tests/paper_layout.py: 8 tasks, 6 methods, 4 seeds) --------
@pytest.fixture
def kept_figures(monkeypatch):
    """Figures the drawers finish, kept open (plt.close deferred) so their layout can be measured."""
    from reproduce.figures.common import plt

    real, kept = plt.close, []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    for fig in kept:
        real(fig)


@pytest.fixture(scope="module")
def paper_results(tmp_path_factory):
    from paper_layout import write_results

    return write_results(tmp_path_factory.mktemp("paper_layout"))


def _boxes(fig):
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return ([leg.get_window_extent(renderer) for leg in legends], [ax.get_window_extent(renderer) for ax in fig.axes])


@pytest.mark.parametrize("name", sorted(set(plots.drawers()) - {"table1", "table2"}))
def test_legends_sit_below_the_panels_at_paper_layout(name, paper_results, kept_figures, tmp_path):
    """No legend box overlaps any panel (the data area), so no legend hides a curve or a bar."""
    plots.draw(name, plots.load_frame(name, paper_results), tmp_path, Options(reps=20, quiet=True))
    boxes = [_boxes(fig) for fig in kept_figures]
    assert name == "fig4" or any(legends for legends, _ in boxes), f"{name}: no legend"  # fig4 labels its rows
    for legends, panels in boxes:
        hits = [(i, j) for i, leg in enumerate(legends) for j, ax in enumerate(panels) if leg.overlaps(ax)]
        assert not hits, f"{name}: legend(s) on panel(s) {hits}"


def test_fig6_is_a_grid_that_reads_at_report_width(paper_results, tmp_path):
    import matplotlib.image

    plots.draw("fig6", plots.load_frame("fig6", paper_results), tmp_path, Options(quiet=True))
    for name in ("fig6", "fig6_training"):
        height, width = matplotlib.image.imread(tmp_path / f"{name}.png").shape[:2]
        assert width <= 1.5 * height and width <= 1500, (name, width, height)  # was 2904 x 440


def test_a_one_task_fig3_keeps_its_panel_height(paper_results, kept_figures, tmp_path):
    """Six methods' legend below one panel: the figure grows, the panel keeps (nearly) the height it
    has in the four-task figure."""
    frame = plots.load_frame("fig3", paper_results)
    plots.draw("fig3", frame, tmp_path / "four", Options(quiet=True))
    plots.draw("fig3", frame[frame["task"] == "walker_walk"], tmp_path / "one", Options(quiet=True))
    four, one = (min(box.height for box in _boxes(fig)[1]) / fig.dpi for fig in kept_figures)
    assert one >= 2.0 and one >= 0.85 * four, (one, four)  # was 1.1 in beside 2.3


@pytest.mark.parametrize("score", [0.0, 30.0])
def test_fig4_axes_span_a_readable_range_when_all_scores_are_equal(score, kept_figures, tmp_path):
    """Equal final returns give zero-width CIs: each panel still spans >= 0.1 normalised-score units
    around the score, with plain tick labels (no 1e-14 offset)."""
    frame = read_results(RESULTS / "fig4.csv", "fig4").assign(**{"return": score})
    plots.draw("fig4", frame, tmp_path, Options(reps=20, quiet=True))
    (fig,) = kept_figures
    fig.canvas.draw()
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        value = 1 - score / 250 if ax.get_title().startswith("Optimality Gap") else score / 250
        assert hi - lo >= 0.1 and lo <= value <= hi, (ax.get_title(), lo, hi)
        assert ax.xaxis.get_offset_text().get_text() == "", ax.get_title()


def test_score_limits():
    assert aggregates.score_limits([0.0], [0.0]) == pytest.approx((-0.005, 0.105))  # kept at >= 0
    assert aggregates.score_limits([1.0], [1.0]) == pytest.approx((0.895, 1.005))   # kept at <= 1
    assert aggregates.score_limits([0.5], [0.5]) == pytest.approx((0.445, 0.555))   # centred
    assert aggregates.score_limits([0.2, 0.3], [0.5, 0.9]) == pytest.approx((0.165, 0.935))  # data + 5% of 0.7


@pytest.mark.parametrize("points", [3, 21])
def test_identical_curves_stay_distinguishable(points):
    """Two labels with the same values (precision's fp32 beside a bf16 that resolved to fp32): the
    lines differ in marker, and their markers sit at different steps when the curve is dense."""
    from reproduce.figures.common import plt
    from reproduce.figures.curves import draw_curves

    rows = [{"method": "moser", "label": label, "variant": variant, "task": "walker_walk", "profile": "small",
             "seed": seed, "step": 1000 * i, "return": 10.0 * i + seed}
            for label, variant in (("MOSER", ""), ("MOSER (fp32)", "fp32")) for seed in (0, 1) for i in range(points)]
    fig, ax = plt.subplots()
    draw_curves(ax, pd.DataFrame(rows), "return")
    first, second = ax.lines
    assert list(first.get_ydata()) == list(second.get_ydata())  # the same curve twice
    assert first.get_marker() not in (None, "None", "") and first.get_marker() != second.get_marker()
    if points > 8:
        def marked(line):
            start, stride = line.get_markevery()
            return set(line.get_xdata()[start::stride])
        assert marked(first) and marked(second) and not marked(first) & marked(second)
    plt.close(fig)


@pytest.mark.parametrize("name", ["fig5a", "camera_variants", "fig3"])
def test_every_label_of_a_figure_has_its_own_colour(name, paper_results):
    """Variants take tab10 colours other than the methods' own (fig5a's w/o NFP was MOSER's red)."""
    from reproduce.figures.common import label_colours

    colours = label_colours(plots.load_frame(name, paper_results))
    assert len(set(colours.values())) == len(colours) > 1, colours


# ----- SUGARL's inverse model (harness check) ---------------------------------------------------
def test_sugarl_inverse_collects_both_terms_and_draws_each_as_its_own_line(tmp_path, monkeypatch):
    """The train source keeps SUGARL's two diagnostics, and the drawer gives each its own line with
    that term's values: the loss is not drawn as the variance (nor either dropped)."""
    from reproduce.figures import curves

    tidy = pd.read_csv(collect("sugarl_inverse", [RunSpec("sugarl", "cheetah_run", 0, "smoke")], root=str(RUNDIRS),
                               out=str(tmp_path)))
    assert list(tidy["inverse_loss"]) == [0.31, 0.22] and list(tidy["motor_action_var"]) == [0.33, 0.41]
    drawn = []
    real = curves.draw_curves
    monkeypatch.setattr(curves, "draw_curves", lambda ax, frame, y, **kw: (drawn.append((frame, y)), real(ax, frame, y, **kw)))
    paths = plots.draw("sugarl_inverse", plots.load_frame("sugarl_inverse", RESULTS), tmp_path, Options(quiet=True))
    assert (tmp_path / "sugarl_inverse.png").exists() and len(paths) == 2
    (frame, y), = drawn
    by_label = {label: sorted(part[y]) for label, part in frame.groupby("label")}
    assert by_label == {"SUGARL: inverse-model loss": [0.21, 0.25, 0.30, 0.32],
                        "SUGARL: motor-action variance": [0.34, 0.36, 0.45, 0.47]}


# ----- SUGARL beside its backbone (harness check) --------------------------------------------------
def test_sugarl_backbone_plans_drqv2_at_drqs_lr_and_draws_every_label_final_by_hand(tmp_path):
    """The experiment's lr1e-3 cell trains DrQ-v2 with lr 1e-3 in its own directory (its default cell
    keeps DrQ-v2's 1e-4), and its table gives each of the four labels its own final mean."""
    from reproduce.experiments import plan

    runs = {(r.method, r.variant, r.seed): r for r in plan("sugarl_backbone", "small", seeds=2)}
    assert set(runs) == {(m, v, s) for m, v in (("sugarl", ""), ("drqv2", ""), ("drq", ""), ("drqv2", "lr1e-3"))
                         for s in (0, 1)}
    assert runs[("drqv2", "lr1e-3", 0)].config.lr == 1e-3 and runs[("drqv2", "", 0)].config.lr == 1e-4
    assert "/lr1e-3/seed0" in runs[("drqv2", "lr1e-3", 0)].run_dir()
    import numpy as np
    import torch

    from baselines.drqv2 import DrqV2Agent

    for variant, lr in (("lr1e-3", 1e-3), ("", 1e-4)):  # where the lr is used: every optimiser of the agent
        agent = DrqV2Agent(runs[("drqv2", variant, 0)].config, 6, (3, 84, 84), 10, torch.device("cpu"),
                           np.random.default_rng(0))
        assert [g["lr"] for o in (agent.encoder_opt, agent.actor_opt, agent.critic_opt) for g in o.param_groups] == [lr] * 3
    plots.draw("sugarl_backbone", plots.load_frame("sugarl_backbone", RESULTS), tmp_path, Options(quiet=True))
    tidy = pd.read_csv(tmp_path / "sugarl_backbone.csv").set_index("label")
    # By hand from the fixture's step-1000 returns (seed 0, seed 1).
    expected = {"SUGARL": (190 + 50) / 2, "DrQ-v2": (40 + 60) / 2, "DrQ-v2 (lr1e-3)": (150 + 170) / 2, "DrQ": (170 + 110) / 2}
    assert {label: tidy.loc[label, "final_mean"] for label in expected} == pytest.approx(expected)
    assert (tidy["seeds"] == 2).all() and len(tidy) == 4
