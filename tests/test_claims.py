"""`reproduce claims` (reproduce/analyses/claims.py, rules.py, next_runs.py): the verdict rule on
hand-made run CSVs (a clear win, a clear loss, overlapping seeds, too few seeds, a missing method),
Welch's interval by hand, the probability of improvement against rliable called directly and
against its definition, the power column, code versions flagged, the table drawn with no runs at
all without torch, and `--next`'s ranking and queue. The rule's calibration under the null is
tests/test_claims_calibration.py."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reproduce.analyses import claims as C
from reproduce.experiments import DMC_TASKS
from moser.config import PAPER_LITERAL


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
    seeds_of(tmp_path, "moser", [800, 810, 790, 800])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90, 100])
    frame = C.load_runs(tmp_path)
    verdict, text = C.task_verdict(C.per_seed(frame, C.Arm("moser"), "walker_walk"),
                                   C.per_seed(frame, C.Arm("dreamerv2"), "walker_walk"))
    assert verdict == C.HOLDS and "800 vs 100" in text and "diff +700" in text
    r = row(C.build_table(frame, tmp_path), "fixed_camera")
    assert r.verdict == C.HOLDS and r.runs == 32 and r.seeds == 4 and r.tasks == 4
    assert "P(A>B) 1.00 [1.00, 1.00]" in r.ours and r.command == ""


def test_clear_loss_does_not_hold(tmp_path: Path):
    seeds_of(tmp_path, "moser", [100, 110, 90, 100])
    seeds_of(tmp_path, "dreamerv2", [800, 810, 790, 800])
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera")
    assert r.verdict == C.FAILS and "P(A>B) 0.00" in r.ours


def test_overlapping_seeds_are_not_enough_evidence(tmp_path: Path):
    seeds_of(tmp_path, "moser", [200, 600, 400, 500])
    seeds_of(tmp_path, "dreamerv2", [300, 500, 450, 350])
    frame = C.load_runs(tmp_path)
    a, b = C.per_seed(frame, C.Arm("moser"), "cheetah_run"), C.per_seed(frame, C.Arm("dreamerv2"), "cheetah_run")
    assert C.task_verdict(a, b)[0] == C.UNSURE
    assert row(C.build_table(frame, tmp_path), "fixed_camera").verdict == C.UNSURE


def test_below_three_seeds_a_side_is_not_enough_seeds_however_far_apart(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810])
    seeds_of(tmp_path, "dreamerv2", [100, 110])
    frame = C.load_runs(tmp_path)
    a, b = C.per_seed(frame, C.Arm("moser"), "cheetah_run"), C.per_seed(frame, C.Arm("dreamerv2"), "cheetah_run")
    assert C.task_verdict(a, b)[0] == "not enough seeds (needs 3 a side)"
    assert C.task_verdict(a.iloc[:1], b.iloc[:1])[1].count("[n/a]") == 2  # one seed: no interval at all
    r = row(C.build_table(frame, tmp_path), "fixed_camera")
    assert r.verdict.startswith("not enough seeds (needs") and r.command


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


def test_welch_interval_of_the_difference_by_hand(tmp_path: Path):
    """a = 10, 20, 30 against b = 0, 0, 0: diff 20, se = sqrt(100/3) (b adds nothing), Welch's df =
    n_a - 1 = 2, t_0.975(2) = 4.303: the interval is 20 -+ 24.84 = [-4.8, +44.8]."""
    for seed, final in enumerate((10.0, 20.0, 30.0)):
        make_run(tmp_path, "moser", "walker_walk", seed, [final, final])
        make_run(tmp_path, "dreamerv2", "walker_walk", seed, [0.0, 0.0])
    frame = C.load_runs(tmp_path)
    verdict, text = C.task_verdict(C.per_seed(frame, C.Arm("moser"), "walker_walk"),
                                   C.per_seed(frame, C.Arm("dreamerv2"), "walker_walk"))
    assert verdict == C.UNSURE and "diff +20 [-5, +45]" in text and "n=3/3" in text


def test_mixed_code_versions_are_flagged(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810, 790])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90], math=None)  # pre-field runs: version 1
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "fixed_camera")
    assert r.code_versions == "1,2" and "predates the reward-mask fix" in r.note


def test_camera_claim_reads_the_final_camera(tmp_path: Path):
    for task in ("cheetah_run", "walker_walk", "reacher_easy"):
        for seed in (0, 1, 2):
            make_run(tmp_path, "moser", task, seed, [1.0, 2.0], camera=(1.5 + 0.1 * seed, 90.0, -40.0 - seed))
    for seed in (0, 1, 2):
        make_run(tmp_path, "moser", "quadruped_run", seed, [1.0, 2.0], camera=(6.0 + seed, 90.0, -30.0 - seed))
    assert row(C.build_table(C.load_runs(tmp_path), tmp_path), "camera").verdict == C.HOLDS
    make_run(tmp_path, "moser", "quadruped_run", 3, [1.0, 2.0], camera=(6.0, 90.0, 30.0))  # a positive elevation
    assert row(C.build_table(C.load_runs(tmp_path), tmp_path), "camera").verdict != C.HOLDS


def test_no_runs_at_all_every_claim_not_run_without_torch(tmp_path: Path):
    """With no run, every claim is 'not run' and names its command; the command itself refuses to
    write that table (tests/test_results_safety.py), and one finished run gives a table without torch."""
    import pandas as pd

    table = C.build_table(C.load_runs(tmp_path / "none"), tmp_path)
    assert len(table) >= 12 and set(table["verdict"]) == {C.NOT_RUN}
    assert table["command"].str.startswith(("reproduce", "bash")).all()
    md = C.to_markdown(table, str(tmp_path / "none"), "small")
    assert "Verdict rule." in md and md.count("**not run**") == len(table)
    make_run(tmp_path / "runs", "moser", "walker_walk", 0, [1.0, 2.0])
    code = (
        "import sys; from reproduce.analyses.claims import main; "
        f"rc = main(['--runs', {str(tmp_path / 'runs')!r}, '--results', {str(tmp_path / 'res')!r}, "
        f"'--figures', {str(tmp_path / 'fig')!r}]); "
        "assert 'torch' not in sys.modules and 'dm_control' not in sys.modules, 'imported torch'; sys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(tmp_path / "res" / "claims.csv").set_index("claim")
    assert table.at["fixed_camera", "runs"] == 1 and (tmp_path / "fig" / "claims.md").exists()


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
    seeds_of(tmp_path, "moser", [200, 600, 700, 350])  # P(A>B) = 9/16 per task: a win in points only
    seeds_of(tmp_path, "dreamerv2", [300, 500, 400, 450])
    verdict, text, n = C.aggregate_verdict(C.load_runs(tmp_path), C.Arm("moser"), C.Arm("dreamerv2"), DMC_TASKS)
    assert n == 4 and "P(A>B) 0.56" in text and verdict == C.UNSURE


def test_aggregate_below_four_seeds_says_why_it_gives_no_verdict(tmp_path: Path):
    seeds_of(tmp_path, "moser", [800, 810, 790])
    seeds_of(tmp_path, "dreamerv2", [100, 110, 90])
    verdict, text, n = C.aggregate_verdict(C.load_runs(tmp_path), C.Arm("moser"), C.Arm("dreamerv2"), DMC_TASKS)
    assert verdict == "not enough seeds (needs 4 a side)" and n == 3
    assert "P(A>B) 1.00" in text and "anti-conservative at 3 seeds x 4 tasks (5.5% false verdicts" in text


def test_unwritable_outputs_are_refused_in_one_line(tmp_path: Path, capsys):
    (tmp_path / "a_file").write_text("x")
    assert C.main(["--runs", str(tmp_path), "--results", str(tmp_path / "a_file" / "r"), "--figures", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write to" in err[0] and "--results" in err[0]
    from reproduce.commands import report

    assert report.main(["--out", str(tmp_path / "a_file" / "report.html")]) == 2
    assert "cannot write to" in capsys.readouterr().err


def test_power_names_the_seeds_that_find_the_papers_difference(tmp_path: Path):
    """Table 1 has MOSER 757 vs SUGARL 716 on walker_walk: +41. Seeds with sd 41 a side make that
    Cohen's d = 1, which needs 17 seeds a side (Cohen 1988, Table 2.4.1)."""
    for seed, offset in enumerate((-41.0, 0.0, 41.0)):
        make_run(tmp_path, "moser", "walker_walk", seed, [0.0, 300.0 + offset])
        make_run(tmp_path, "sugarl", "walker_walk", seed, [0.0, 250.0 + offset])
    r = row(C.build_table(C.load_runs(tmp_path), tmp_path), "sugarl")
    walker = next(p for p in r.power.split("; moser vs") if "walker_walk (n=3/3)" in p)
    assert "paper +41 (757 vs 716) needs 17 seeds a side" in walker and "sd 41/41 (ours/ours)" in walker
    found = float(walker.split("now finds +-")[1].split()[0].rstrip(";"))
    # Welch at 3 a side (df 4): beyond the normal approximation (z_0.975 + z_0.8) * 41 * sqrt(2/3) = 94.
    assert 94 < found < 400
    # Cheetah has no runs: the paper's own spreads (64 and 110) plan it.
    assert "moser vs sugarl on cheetah_run (n=0/0): sd 64/110 (paper/paper); paper +443" in r.power


# ----------------------------------------------------------------------------- --next
def _judged(*needs_by_claim):
    from types import SimpleNamespace

    return [(SimpleNamespace(id=cid), C.Verdict(C.NOT_RUN, "", needs=tuple(needs))) for cid, needs in needs_by_claim]


def test_next_ranks_claims_settled_per_cpu_hour(tmp_path: Path):
    """Projected CPU hours at `small` (results/bench): SUGARL 1.4 a run, DrQ 1.7, MF-joint 1.3. x is
    one claim in 3 SUGARL runs: 1/4.1 claims per hour. h is one claim over two comparisons, each worth
    half: 2 DrQ runs (0.5/3.3) and 3 MF-joint runs (0.5/3.9). So x, then h's DrQ, then h's MF-joint;
    counting each comparison as a whole claim would put DrQ (1/3.3) and MF-joint (1/3.9) first."""
    from reproduce.analyses import next_runs

    w = ("walker_walk",)
    judged = _judged(("x", [C.Need((C.Arm("sugarl"),), w, 3, "x")]),
                     ("h", [C.Need((C.Arm("drq"),), w, 2, "h1"), C.Need((C.Arm("mf_joint"),), w, 3, "h2")]))
    plan = next_runs.rank(judged, C.load_runs(tmp_path), root=str(tmp_path / "lanes"))
    assert [(r.key[0], r.key[3]) for r in plan.runs] == [("sugarl", 0), ("sugarl", 1), ("sugarl", 2), ("drq", 0), ("drq", 1),
                                                        ("mf_joint", 0), ("mf_joint", 1), ("mf_joint", 2)]
    assert [r.completes for r in plan.runs if r.completes] == [["x: x"], ["h: h1"], ["h: h2"]]
    assert 1.0 < plan.runs[0].hours < 2.0
    assert plan.runs[0].command("small").endswith(f"--run-dir {tmp_path}/lanes/sugarl/walker_walk/small/default/seed0")
    # A seed already finished is not asked for again.
    make_run(tmp_path, "sugarl", "walker_walk", 1, [1.0, 2.0])
    plan = next_runs.rank(judged[:1], C.load_runs(tmp_path), root=str(tmp_path / "lanes"))
    assert [r.key[3] for r in plan.runs] == [0, 2]


def test_next_counts_a_run_that_claims_share_once(tmp_path: Path):
    """y needs 3 MOSER runs (2.7 CPU-h each: 1/8 claims per hour); z needs the same 3 and 3 MF-joint
    (1/11.9, but 1/3.9 once y's runs are in); u needs 3 MB-free (2.9 each: 1/8.7). So y, z, u, and
    MOSER's runs are listed once for both; charging z for y's runs again would put u before z."""
    from reproduce.analyses import next_runs

    w, moser = ("walker_walk",), C.Arm("moser")
    judged = _judged(("y", [C.Need((moser,), w, 3, "y")]), ("z", [C.Need((moser, C.Arm("mf_joint")), w, 3, "z")]),
                     ("u", [C.Need((C.Arm("mb_free"),), w, 3, "u")]))
    plan = next_runs.rank(judged, C.load_runs(tmp_path), root=str(tmp_path))
    assert [r.key[0] for r in plan.runs] == ["moser"] * 3 + ["mf_joint"] * 3 + ["mb_free"] * 3
    assert plan.runs[0].claims == ["y", "z"] and len({r.key for r in plan.runs}) == 9


def test_next_leaves_out_what_is_out_of_reach(tmp_path: Path):
    from reproduce.analyses import next_runs

    judged = _judged(("far", [C.Need((C.Arm("moser"),), ("walker_walk",), 40, "far"),
                              C.Need((C.Arm("moser"),), ("walker_walk",), None, "farther")]))
    plan = next_runs.rank(judged, C.load_runs(tmp_path), max_seeds=10, root=str(tmp_path))
    assert plan.runs == [] and len(plan.left_out) == 2 and "needs 40 seeds a side" in plan.left_out[0]
    assert "more than 1000" in plan.left_out[1]


def test_next_prints_and_writes_the_queue_only_when_asked(tmp_path: Path, capsys):
    seeds_of(tmp_path / "runs", "moser", [800, 810], tasks=("walker_walk",))
    real = Path("scripts/evidence_queue.txt")
    before = real.read_bytes() if real.exists() else None
    args = ["--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "res"), "--figures", str(tmp_path / "fig"),
            "--lane-root", "/lanes"]
    assert C.main([*args, "--next"]) == 0
    out = capsys.readouterr().out
    assert "ranked by undecided claims settled per projected CPU-hour" in out
    assert ("reproduce train --preset small --method moser --task walker_walk --seed 2 "
            "--run-dir /lanes/moser/walker_walk/small/default/seed2") in out
    assert not (tmp_path / "res").exists() and not (tmp_path / "fig").exists()  # --next writes no table
    queue = tmp_path / "queue.txt"
    assert C.main([*args, "--next", "--write-queue", str(queue)]) == 0
    assert (real.read_bytes() if real.exists() else None) == before  # the lanes' queue is never touched here
    lines = queue.read_text().splitlines()
    assert lines[0].startswith("# ") and all(line.startswith("#") for line in lines[:5])
    runs = [line.split() for line in lines if not line.startswith("#")]
    assert runs and len({tuple(r[:4]) for r in runs}) == len(runs)  # each run once
    assert all(len(r) >= 4 and r[3].isdigit() for r in runs)
    assert ["moser", "walker_walk", "default", "2"] in runs
    # A variant its experiment defines on walker only still carries its overrides on another task.
    dmin = [r for r in runs if r[2] == "paper-literal-dmin1-scale" and r[1] == "cheetah_run"]
    assert dmin and dmin[0][4:] == [*PAPER_LITERAL, "camera.d_min=1", "sensor_scale=0.25,4.5,4.5"]
    with pytest.raises(SystemExit):
        C.main([*args, "--write-queue", str(queue)])  # --write-queue needs --next
