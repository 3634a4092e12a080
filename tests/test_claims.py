"""`reproduce claims` (reproduce/analyses/claims.py): the verdict rule on hand-made run CSVs (a clear win, a
clear loss, overlapping seeds, a missing method), the probability of improvement against rliable
called directly and against its definition, code versions flagged, and the table drawn with no
runs at all, without torch."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reproduce.analyses import claims as C
from reproduce.experiments import DMC_TASKS


def make_run(root: Path, method: str, task: str, seed: int, returns: list[float], variant: str = "default",
             done: bool = True, camera=(3.0, 90.0, -45.0), math: int | None = 2) -> Path:
    """A run directory as the trainer leaves it: eval.csv (one row per evaluation), env.json, DONE."""
    run = root / method / task / "small" / variant / f"seed{seed}"
    run.mkdir(parents=True)
    lines = ["step,return,final_camera_d,final_camera_az,final_camera_el"]
    lines += [f"{10_000 * i},{r},{camera[0]},{camera[1]},{camera[2]}" for i, r in enumerate(returns)]
    (run / "eval.csv").write_text("\n".join(lines) + "\n")
    (run / "env.json").write_text(json.dumps({} if math is None else {"learning_math": math}))
    if done:
        (run / "DONE").write_text("100000\n")
    return run


def seeds_of(root: Path, method: str, finals: list[float], tasks=DMC_TASKS, **kw) -> None:
    for task in tasks:
        for seed, final in enumerate(finals):
            make_run(root, method, task, seed, [50.0, final / 2, final], **kw)


def row(table, claim: str):
    return table.set_index("claim").loc[claim]


def test_clear_win_holds_per_task_and_in_aggregate(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810, 790])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90])
    frame = C.load_runs(tmp_path)
    verdict, text = C.task_verdict(C.per_seed(frame, C.Arm("moser"), "walker_walk"),
                                   C.per_seed(frame, C.Arm("dreamerv2"), "walker_walk"))
    assert verdict == C.HOLDS and "800 vs 100" in text and "diff +700" in text
    r = row(C.build_table(frame, tmp_path), "fixed_camera")
    assert r.verdict == C.HOLDS and r.runs == 24 and r.seeds == 3 and r.tasks == 4
    assert "P(A>B) 1.00 [1.00, 1.00]" in r.ours


def test_clear_loss_does_not_hold(tmp_path: Path):
    seeds_of(tmp_path, "moser", [100, 110, 90])
    seeds_of(tmp_path, "dreamerv2", [800, 810, 790])
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera")
    assert r.verdict == C.FAILS and "P(A>B) 0.00" in r.ours


def test_overlapping_seeds_are_not_enough_evidence(tmp_path: Path):
    seeds_of(tmp_path, "moser", [200, 600])
    seeds_of(tmp_path, "dreamerv2", [300, 500])
    frame = C.load_runs(tmp_path)
    a, b = C.per_seed(frame, C.Arm("moser"), "cheetah_run"), C.per_seed(frame, C.Arm("dreamerv2"), "cheetah_run")
    assert C.task_verdict(a, b)[0] == C.UNSURE
    assert row(C.build_table(frame, tmp_path), "fixed_camera").verdict == C.UNSURE
    # One seed a side is never a verdict, however far apart.
    assert C.task_verdict(a.iloc[:1].assign(final=900.0, mean=900.0), b.iloc[:1])[0] == C.UNSURE


def test_missing_method_is_not_run_and_names_its_command(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810])
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "sugarl")
    assert r.verdict == C.NOT_RUN and "--methods moser sugarl" in r.command
    assert "cheetah_run 537 vs 94" in r.paper  # the paper's numbers beside ours (appendix Table 1)


def test_unfinished_runs_do_not_count(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810, 790])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90], done=False)
    assert row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera").verdict == C.NOT_RUN


def test_probability_of_improvement_is_rliables_and_its_definition():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 1, (4, 3)), rng.uniform(0, 1, (4, 3))
    y[1, 2] = x[0, 2]  # a tie counts one half
    stats = C.improvement(x, y, reps=200)
    from rliable import metrics

    assert stats["P(A>B)"][0] == pytest.approx(metrics.probability_of_improvement(x, y))
    by_hand = np.mean([np.mean([(a > b) + 0.5 * (a == b) for a in x[:, t] for b in y[:, t]]) for t in range(3)])
    assert stats["P(A>B)"][0] == pytest.approx(by_hand)
    iqm = lambda m: np.mean(np.sort(m.ravel())[3:9])  # noqa: E731 - the middle half of 12 scores
    assert stats["IQM diff"][0] == pytest.approx(iqm(x) - iqm(y))
    low, high = stats["P(A>B)"][1:]
    assert 0 <= low <= stats["P(A>B)"][0] <= high <= 1


def test_bootstrap_ci_of_the_difference_by_hand():
    a, b = np.array([10.0, 20.0]), np.array([0.0, 0.0])
    point, low, high = C.bootstrap_diff(a, b, reps=4000)
    assert point == 15.0 and low == pytest.approx(10.0) and high == pytest.approx(20.0)  # resamples of 2 seeds: 10, 15, 20


def test_mixed_code_versions_are_flagged(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810, 790])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90], math=None)  # pre-field runs: version 1
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera")
    assert r.code_versions == "1,2" and "predates the reward-mask fix" in r.note


def test_camera_claim_reads_the_final_camera(tmp_path: Path):
    for task in ("cheetah_run", "walker_walk", "reacher_easy"):
        for seed in (0, 1):
            make_run(tmp_path, "moser", task, seed, [1.0, 2.0], camera=(1.5 + 0.1 * seed, 90.0, -40.0))
    for seed in (0, 1):
        make_run(tmp_path, "moser", "quadruped_run", seed, [1.0, 2.0], camera=(6.0 + seed, 90.0, -30.0))
    assert row(C.build_table(C.load_runs(tmp_path), tmp_path), "camera").verdict == C.HOLDS
    make_run(tmp_path, "moser", "quadruped_run", 2, [1.0, 2.0], camera=(6.0, 90.0, 30.0))  # a positive elevation
    assert row(C.build_table(C.load_runs(tmp_path), tmp_path), "camera").verdict != C.HOLDS


def test_no_runs_at_all_every_claim_not_run_without_torch(tmp_path: Path):
    code = (
        "import sys; from reproduce.analyses.claims import main; "
        f"rc = main(['--runs', {str(tmp_path / 'none')!r}, '--results', {str(tmp_path / 'res')!r}, "
        f"'--figures', {str(tmp_path / 'fig')!r}]); "
        "assert 'torch' not in sys.modules and 'dm_control' not in sys.modules, 'imported torch'; sys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    import pandas as pd

    table = pd.read_csv(tmp_path / "res" / "claims.csv")
    assert len(table) >= 12 and set(table["verdict"]) == {C.NOT_RUN}
    assert table["command"].str.startswith(("reproduce", "bash")).all()
    md = (tmp_path / "fig" / "claims.md").read_text()
    assert "Verdict rule." in md and md.count("**not run**") == len(table)


def test_a_corrupt_eval_csv_is_one_error_line(tmp_path: Path, capsys):
    run = make_run(tmp_path, "moser", "walker_walk", 0, [1.0])
    (run / "eval.csv").write_text("not,a\n\"broken")
    assert C.main(["--runs", str(tmp_path), "--results", str(tmp_path / "r"), "--figures", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "eval.csv" in err[0]


def test_final_and_mean_over_evaluations_must_agree(tmp_path: Path):
    """A late win whose curve was behind all along: the final CI says yes, the mean over evaluations no."""
    for seed in range(3):
        make_run(tmp_path, "moser", "walker_walk", seed, [0.0, 0.0, 800.0])
        make_run(tmp_path, "dreamerv2", "walker_walk", seed, [400.0, 400.0, 100.0])
    frame = C.load_runs(tmp_path)
    verdict, _ = C.task_verdict(C.per_seed(frame, C.Arm("moser"), "walker_walk"),
                                C.per_seed(frame, C.Arm("dreamerv2"), "walker_walk"))
    assert verdict == C.UNSURE


def test_one_task_does_not_establish_a_claim_over_every_task(tmp_path: Path):
    for seed, (a, b) in enumerate([(800, 100), (810, 110), (790, 90)]):
        make_run(tmp_path, "moser", "walker_walk", seed, [50.0, a])
        make_run(tmp_path, "dreamerv2", "walker_walk", seed, [50.0, b])
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera")
    assert r.verdict == C.UNSURE and r.ours.startswith("walker_walk: holds")


def test_aggregate_needs_the_interval_not_the_point(tmp_path: Path):
    seeds_of(tmp_path, "moser", [200, 600, 700])  # P(A>B) = 6/9 per task, IQM 550 vs 400: a win in points only
    seeds_of(tmp_path, "dreamerv2", [300, 500, 400])
    verdict, text, n = C.aggregate_verdict(C.load_runs(tmp_path), C.Arm("moser"), C.Arm("dreamerv2"), DMC_TASKS)
    assert n == 3 and "P(A>B) 0.67" in text and verdict == C.UNSURE


def test_unwritable_outputs_are_refused_in_one_line(tmp_path: Path, capsys):
    (tmp_path / "a_file").write_text("x")
    assert C.main(["--runs", str(tmp_path), "--results", str(tmp_path / "a_file" / "r"), "--figures", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write to" in err[0] and "--results" in err[0]
    from reproduce.commands import report

    assert report.main(["--out", str(tmp_path / "a_file" / "report.html")]) == 2
    assert "cannot write to" in capsys.readouterr().err
