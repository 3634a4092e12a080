"""Results only grow (docs/experiments.md, "Results"): collection and the claims table never write fewer
runs than the file they replace unless asked, refuse when they find nothing, and write files others can read."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from reproduce.registry import RunSpec
from reproduce.results.collect import ResultsError, collect

RUNS = [RunSpec("moser", "walker_walk", seed, "smoke") for seed in (0, 1)]


def _write_run(root: Path, run: RunSpec, returns: list[float]) -> None:
    folder = Path(run.run_dir(str(root)))
    folder.mkdir(parents=True)
    lines = ["step,return"] + [f"{1000 * i},{r}" for i, r in enumerate(returns)]
    (folder / "eval.csv").write_text("\n".join(lines) + "\n")


def test_a_narrower_collection_keeps_the_other_runs_unless_replace(tmp_path):
    runs, out = tmp_path / "runs", tmp_path / "results"
    _write_run(runs, RUNS[0], [1.0, 2.0])
    _write_run(runs, RUNS[1], [3.0, 4.0, 5.0])
    path = collect("fig3", RUNS, root=str(runs), out=str(out))
    assert len(pd.read_csv(path)) == 5
    elsewhere = tmp_path / "other_runs"
    _write_run(elsewhere, RUNS[0], [7.0, 8.0])  # seed 0 again, now with other numbers; seed 1 is not here
    frame = pd.read_csv(collect("fig3", RUNS, root=str(elsewhere), out=str(out)))
    assert sorted(frame[frame.seed == 0]["return"]) == [7.0, 8.0]  # a gathered run replaces its own rows
    assert sorted(frame[frame.seed == 1]["return"]) == [3.0, 4.0, 5.0]  # the run not found is kept
    frame = pd.read_csv(collect("fig3", RUNS, root=str(elsewhere), out=str(out), replace=True))
    assert set(frame.seed) == {0} and len(frame) == 2


def test_nothing_to_collect_writes_nothing(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "fig3.csv").write_text("kept\n")
    with pytest.raises(ResultsError, match="nothing written, .*fig3.csv is kept"):
        collect("fig3", RUNS, root=str(tmp_path / "typo"), out=str(out))
    with pytest.raises(ResultsError, match="nothing written"):
        collect("fig3", [], root=str(tmp_path / "typo"), out=str(out))
    assert (out / "fig3.csv").read_text() == "kept\n"


def test_results_are_readable_by_others(tmp_path):
    runs = tmp_path / "runs"
    _write_run(runs, RUNS[0], [1.0])
    old = os.umask(0o022)
    try:
        path = collect("fig3", RUNS[:1], root=str(runs), out=str(tmp_path / "results"))
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


def test_progress_off_a_terminal_is_one_line_per_finished_run(tmp_path, capsys):
    """A sweep's output in a log file (not a terminal, as under pytest) gets no redrawn bar, only a
    line when a run finishes."""
    from reproduce.sweep.jobs import Progress, train_job

    jobs = [train_job(run, str(tmp_path)) for run in RUNS]
    bar = Progress(jobs)
    Path(jobs[1].run_dir).mkdir(parents=True)
    (Path(jobs[1].run_dir) / "DONE").write_text("1200\n")
    bar.update(force=True)
    bar.update(force=True)  # no second line for the same run
    bar.close()
    err = capsys.readouterr().err
    assert err.count("[sweep] finished") == 1 and f"{jobs[1].run_dir} (1/2 runs done)" in err
    assert "env steps" not in err and "\r" not in err


def test_an_unreadable_run_keeps_its_rows_even_with_replace(tmp_path, capsys):
    """--replace drops runs that are gone, never a run whose CSV broke: its previous rows stay."""
    runs, out = tmp_path / "runs", tmp_path / "results"
    _write_run(runs, RUNS[0], [1.0, 2.0])
    _write_run(runs, RUNS[1], [3.0, 4.0, 5.0])
    collect("fig3", RUNS, root=str(runs), out=str(out))
    (Path(RUNS[1].run_dir(str(runs))) / "eval.csv").write_bytes(b"\x00\x01\xff not,a\ncsv\x00")
    frame = pd.read_csv(collect("fig3", RUNS, root=str(runs), out=str(out), replace=True))
    assert sorted(frame[frame.seed == 1]["return"]) == [3.0, 4.0, 5.0]
    assert "its previous rows" in capsys.readouterr().err


def _claims_files(tmp_path: Path) -> tuple[Path, Path, dict[str, bytes]]:
    """A results and a figures folder holding a claims table as `reproduce claims` wrote it from
    two finished runs, and their bytes."""
    from reproduce.analyses import claims as C

    runs, results, figures = tmp_path / "runs", tmp_path / "results", tmp_path / "figures"
    for seed in (0, 1):
        run = runs / "moser" / "walker_walk" / "small" / "default" / f"seed{seed}"
        run.mkdir(parents=True)
        (run / "eval.csv").write_text("step,return\n0,1.0\n1000,2.0\n")
        (run / "DONE").write_text("1000\n")
    assert C.main(["--runs", str(runs), "--results", str(results), "--figures", str(figures)]) == 0
    files = {str(p): p.read_bytes() for p in (results / "claims.csv", figures / "claims.md")}
    return results, figures, files


def _claims_refused(argv: list[str], files: dict[str, bytes], capsys) -> str:
    """Run `reproduce claims ARGV`; assert exit 2, one stderr line, the tables byte-identical; the line."""
    from reproduce.analyses import claims as C

    capsys.readouterr()
    assert C.main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert {path: Path(path).read_bytes() for path in files} == files
    return lines[0]


def test_claims_with_no_finished_run_refuse_and_keep_the_tables_byte_identical(tmp_path, capsys):
    results, figures, files = _claims_files(tmp_path)
    out = ["--results", str(results), "--figures", str(figures)]
    unfinished = tmp_path / "unfinished" / "moser" / "walker_walk" / "small" / "default" / "seed0"
    unfinished.mkdir(parents=True)
    (unfinished / "eval.csv").write_text("step,return\n0,1.0\n")
    (tmp_path / "empty").mkdir()
    for runs, profile, said in [(tmp_path / "typo", "small", "is not a folder"),
                                (tmp_path / "empty", "small", "found none"),
                                (tmp_path / "runs", "paper", "found none"),  # the runs are of profile small
                                (tmp_path / "unfinished", "small", "found 1 unfinished")]:
        line = _claims_refused(["--runs", str(runs), "--profile", profile, *out], files, capsys)
        assert f"{runs}/*/*/{profile}/*/seed*/eval.csv" in line and said in line and "nothing written" in line


def test_claims_never_write_fewer_runs_than_they_replace_unless_replace(tmp_path, capsys):
    results, figures, files = _claims_files(tmp_path)
    out = ["--results", str(results), "--figures", str(figures)]
    fewer = tmp_path / "fewer"
    shutil.copytree(tmp_path / "runs", fewer)
    shutil.rmtree(fewer / "moser" / "walker_walk" / "small" / "default" / "seed1")
    line = _claims_refused(["--runs", str(fewer), *out], files, capsys)
    assert "fewer runs behind" in line and "fixed_camera 2 -> 1" in line and "--replace" in line
    from reproduce.analyses import claims as C

    assert C.main(["--runs", str(fewer), *out, "--replace"]) == 0
    table = pd.read_csv(results / "claims.csv").set_index("claim")
    assert table.at["fixed_camera", "runs"] == 1 and table.at["fixed_camera", "runs_root"] == str(fewer)


def test_collection_takes_every_seed_on_disk_unless_seeds_are_given(tmp_path, capsys, monkeypatch):
    """small plans 2 seeds, but a verdict needs 3: a third seed's finished run must reach the results
    without --seeds; an explicit --seeds 2 still means seeds 0 and 1."""
    import shutil

    from reproduce import cli

    source = Path(__file__).resolve().parents[1] / "results/evidence/moser/walker_walk/small/default"
    runs = tmp_path / "runs/moser/walker_walk/small/default"
    for seed in (0, 1, 2):
        shutil.copytree(source / f"seed{seed}", runs / f"seed{seed}", ignore=shutil.ignore_patterns("log.txt", "camera_path.csv"))
    monkeypatch.chdir(tmp_path)
    base = ["fig3", "--profile", "small", "--collect-only", "--runs", "runs", "--tasks", "walker_walk", "--methods", "moser",
            "--no-progress"]
    for extra, seeds in (([], [0, 1, 2]), (["--seeds", "2", "--results", "two"], [0, 1])):
        assert cli.main(base + extra) == 0
        out = capsys.readouterr().out
        tidy = pd.read_csv(tmp_path / (extra[-1] if extra else "results") / "fig3.csv")
        assert sorted(set(tidy["seed"])) == seeds, out
        assert f"[sweep] {len(seeds)} of {len(seeds)} runs collected" in out


def test_a_sweep_with_one_unreadable_eval_csv_says_how_many_it_collected(tmp_path, capsys, monkeypatch):
    """Two finished runs, one eval.csv broken: the summary says 1 of 2, not '2 runs collected'."""
    import shutil

    from reproduce import cli

    source = Path(__file__).resolve().parents[1] / "results/evidence/moser/walker_walk/small/default/seed0"
    runs = tmp_path / "runs/moser/walker_walk/small/default"
    for seed in (0, 1):
        shutil.copytree(source, runs / f"seed{seed}", ignore=shutil.ignore_patterns("log.txt", "camera_path.csv"))
    (runs / "seed1/eval.csv").write_text("step,return\n0,abc\n")
    monkeypatch.chdir(tmp_path)
    cli.main(["fig3", "--profile", "small", "--collect-only", "--runs", "runs", "--tasks", "walker_walk",
              "--methods", "moser", "--no-progress"])
    out = capsys.readouterr()
    assert "[sweep] 1 of 2 runs collected" in out.out + out.err
    assert "1 not collected (named above)" in out.out + out.err
