"""The sweep runner and its command line: a real smoke sweep through the local pool (2 workers),
killed midway with SIGKILL to its process group and run again; the corrupt-checkpoint fallback;
failures, retries, dependencies and busy runs; bad input and the dry run (no training)."""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from reproduce import cli
from reproduce.sweep.jobs import BUSY, Job, run_local, run_state
from runtools import lock_held_elsewhere, rows, run_train

SWEEP = ["fig3", "--profile", "smoke", "--tasks", "walker_walk", "--methods", "moser", "mf_multiview"]
RUNS = {m: Path(f"runs/{m}/walker_walk/smoke/default/seed0") for m in ("moser", "mf_multiview")}


def reproduce(cwd: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reproduce", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def expected_eval_steps(method: str) -> list[int]:
    """Evaluation steps of a smoke run on walker_walk, from the schedule (not from the trainer):
    one evaluation at step 0, then at the first episode end at or past each eval_every multiple,
    and at the end."""
    from harness.envs.tasks import get_task
    from reproduce.registry import method_config

    cfg, task = method_config(method, "smoke", task="walker_walk"), get_task("walker_walk")
    episode = task.episode_steps * task.action_repeat
    steps, s, next_eval = [0], 0, cfg.eval_every_env_steps
    while s < cfg.total_env_steps:
        s += episode
        if s >= next_eval or s >= cfg.total_env_steps:
            steps.append(s)
            next_eval = (s // cfg.eval_every_env_steps + 1) * cfg.eval_every_env_steps
    return steps


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory) -> Path:
    """The smoke sweep killed (SIGKILL to its process group) after a mid-run checkpoint, then rerun to the end."""
    cwd = tmp_path_factory.mktemp("sweep")
    cmd = [sys.executable, "-m", "reproduce", *SWEEP, "--workers", "2"]
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)  # its own process group: the workers are in it
    t0, deadline = time.time(), time.time() + 400
    logs = [cwd / r / "log.txt" for r in RUNS.values()]
    while not any(p.exists() and "[checkpoint] env step 1,000" in p.read_text() for p in logs):
        assert proc.poll() is None and time.time() < deadline, proc.stdout.read()
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_after = time.time() - t0
    assert not all((cwd / r / "DONE").exists() for r in RUNS.values()), "the kill came too late"
    (cwd / "status_after_kill.txt").write_text(reproduce(cwd, "status", *SWEEP).stdout)
    t1 = time.time()
    again = reproduce(cwd, *SWEEP, "--workers", "2")
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "2 done, 0 failed" in again.stdout
    print(f"smoke sweep: killed after {killed_after:.0f} s, rerun finished in {time.time() - t1:.0f} s")
    return cwd


def test_killed_sweep_resumes_with_no_duplicate_and_no_missing_row(killed_and_resumed: Path):
    cwd = killed_and_resumed
    assert any("[resume]" in (cwd / r / "log.txt").read_text() for r in RUNS.values())
    for method, run in RUNS.items():
        steps = [int(float(r["step"])) for r in rows(cwd / run / "eval.csv")]
        assert steps == expected_eval_steps(method), (method, steps)
        train_steps = [int(float(r["step"])) for r in rows(cwd / run / "train.csv")]
        assert train_steps == expected_eval_steps(method)[1:], (method, train_steps)  # one row per episode
    results = cwd / "results" / "fig3.csv"
    if results.exists():  # reproduce.results.collect is in this checkout
        with open(results, newline="") as fh:
            keys = Counter((r["method"], r["task"], r["seed"], int(float(r["step"]))) for r in csv.DictReader(fh))
        assert set(keys.values()) == {1}, "duplicate rows"
        assert set(keys) == {(m, "walker_walk", "0", s) for m in RUNS for s in expected_eval_steps(m)}


def test_rerun_of_a_finished_sweep_trains_nothing_and_status_says_done(killed_and_resumed: Path):
    cwd = killed_and_resumed
    after_kill = (cwd / "status_after_kill.txt").read_text()
    # The smoke budget (1,200) in whole walker episodes: the 2,000 env steps the run really trains.
    assert "stopped" in after_kill and "step 1,000 / 2,000" in after_kill, after_kill
    before = {m: (cwd / r / "eval.csv").read_text() for m, r in RUNS.items()}
    again = reproduce(cwd, *SWEEP, "--workers", "2", "--no-progress", "--figures", "figs_elsewhere")
    assert again.returncode == 0 and "2 done, 0 failed" in again.stdout and "started" not in again.stdout
    assert before == {m: (cwd / r / "eval.csv").read_text() for m, r in RUNS.items()}
    assert (cwd / "figs_elsewhere" / "fig3.png").exists()  # --figures moves the drawing, nothing else
    status = reproduce(cwd, "status", *SWEEP)
    assert status.returncode == 0 and "2 runs: 2 done, 0 running, 0 stopped, 0 failed, 0 not started" in status.stdout
    dry = reproduce(cwd, *SWEEP, "--dry-run")
    assert "2 runs (2 done, 0 to do)" in dry.stdout and "0 to do" in dry.stdout


def test_corrupt_checkpoint_falls_back_to_the_previous_one(killed_and_resumed: Path, tmp_path: Path):
    source = killed_and_resumed / RUNS["moser"]
    run = tmp_path / "copy"
    shutil.copytree(source, run, ignore=shutil.ignore_patterns(".sweep.lock"))
    (run / "DONE").unlink()
    ckpt = run / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 3])  # a copy cut short
    args = ["--method", "moser", "--task", "walker_walk", "--preset", "smoke", "--seed", "0", "--run-dir", str(run)]
    done = run_train(*args)
    assert f"{ckpt} cannot be loaded" in done.stdout and "Traceback" not in done.stdout + done.stderr
    assert "resuming from the previous checkpoint" in done.stdout and "from env step 1,000" in done.stdout
    for name in ("train.csv", "eval.csv"):  # the redone episode gives the same rows (CPU determinism)
        assert rows(run / name) == rows(source / name), name
    assert (run / "checkpoint.corrupt.pt").exists() and (run / "DONE").exists()
    # Both checkpoints unreadable: a clear refusal naming them, no traceback.
    (run / "DONE").unlink()
    for name in ("checkpoint.pt", "checkpoint.prev.pt"):
        (run / name).write_bytes(b"not a checkpoint")
    bad = subprocess.run([sys.executable, "-m", "reproduce", "train", *args], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 3 and "checkpoint.prev.pt cannot be loaded" in bad.stderr, bad.stderr[-2000:]
    assert "Traceback" not in bad.stderr


def _bad_job(run_dir: Path, depends=()) -> Job:
    """A job that fails at once: its config has an unknown field."""
    kwargs = dict(method="moser", task="walker_walk", seed=0, profile="smoke", overrides=("no_such_field=1",),
                  run_dir=str(run_dir))
    return Job(str(run_dir), "reproduce.sweep.jobs:train_run", tuple(kwargs.items()), tuple(depends), 1200, "moser", "smoke")


def test_failed_run_is_retried_once_then_reported_and_dependents_skipped(tmp_path: Path):
    bad = _bad_job(tmp_path / "bad")
    child = _bad_job(tmp_path / "child", depends=[bad.run_dir])
    orphan = _bad_job(tmp_path / "orphan", depends=[str(tmp_path / "elsewhere")])
    report = run_local([bad, child, orphan], workers=2, progress=False)
    assert report.failed == [(bad.run_dir, str(tmp_path / "bad" / "log.txt"))]
    assert dict(report.skipped) == {child.run_dir: f"its dependency {bad.run_dir} did not finish in this sweep "
                                                   "(failed, skipped or busy elsewhere)",
                                    orphan.run_dir: f"it depends on {tmp_path / 'elsewhere'}, which is neither "
                                                    "finished nor part of this sweep"}
    log = (tmp_path / "bad" / "log.txt").read_text()
    assert log.count(f"start {bad.run_dir} ") == 2  # the attempt and one retry
    assert "no_such_field" in (tmp_path / "bad" / "FAILED").read_text()
    state = run_state(bad)
    assert state.status == "failed" and state.log == str(tmp_path / "bad" / "log.txt")


def test_the_run_lock_is_reentrant_in_its_process_and_exclusive_across_processes(tmp_path: Path):
    """A sweep worker holds the lock and the trainer it calls takes it again (same process): both get
    it, the inner release keeps the outer hold, and another process is refused until the outer ends."""
    from harness.rundir import RunDir

    run = RunDir(tmp_path / "run")
    probe = ("import sys; from harness.rundir import RunDir\n"
             f"with RunDir({str(run.path)!r}).lock() as held:\n    sys.exit(0 if held else 3)\n")
    other = lambda: subprocess.run([sys.executable, "-c", probe], timeout=60).returncode  # noqa: E731
    with run.lock() as outer:
        with run.lock() as inner:
            assert outer and inner
        assert other() == 3 and run.lock_held() is False  # held by this process, so not "by another"
    assert other() == 0


def test_a_run_trained_elsewhere_is_left_alone(tmp_path: Path):
    job = _bad_job(tmp_path / "busy")
    Path(job.run_dir).mkdir()
    with lock_held_elsewhere(Path(job.run_dir)):
        assert run_state(job).status == "running"
        report = run_local([job], progress=False)
    assert report.busy == [job.run_dir] and not report.failed
    assert BUSY == 75 and run_state(job).status == "not started"


@pytest.mark.parametrize("argv, message", [
    (["fig9"], "experiments: fig3, fig4"),
    (["fig3", "--profile", "huge"], "invalid choice: 'huge' (choose from 'smoke', 'small', 'paper')"),
    (["fig3", "--tasks", "walker_run"], "unknown task 'walker_run'; valid: cheetah_run"),
    (["fig3", "--methods", "dreamer"], "unknown method 'dreamer'; valid: moser"),
    (["fig3", "--methods", "drq"], "method 'drq' is not part of fig3; its methods: moser, sugarl"),
    (["fig4", "--tasks", "walker_walk"], "task 'walker_walk' is not part of fig4"),
    (["fig3", "--seeds", "0"], "--seeds must be >= 1"),
    (["ablation", "--remove", "everything"], "unknown part 'everything'; valid: vwm, amim, nfp, frm"),
    (["status", "fig9"], "unknown experiment 'fig9'"),
])
def test_bad_input_is_refused_with_the_valid_names(argv, message, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as stop:  # argparse's own refusal (an invalid choice) exits from within parse_args
        code = stop.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_dry_run_counts_runs_steps_and_projects_hours(tmp_path: Path):
    bench = tmp_path / "bench"
    bench.mkdir()
    rate = 50.0  # env steps per second of moser smoke; mf_multiview has no benchmark
    (bench / "baselines.json").write_text(json.dumps({"results": [
        {"method": "moser", "preset": "smoke", "training_loop_env_steps_per_s": rate, "collect_ms_per_agent_step": 20.0,
         "task": "walker_walk"}]}))
    (bench / "moser_gpu.json").write_text(json.dumps({"results": [
        {"preset": "smoke", "training_loop_env_steps_per_s": 4 * rate}]}))
    (bench / "replay_compression.json").write_text(json.dumps({"summary": {"npz-zlib-6": {
        "bytes_per_step_by_task": {"walker_walk": 1000.0}}}}))
    (bench / "footprint.json").write_text(json.dumps({"results": [  # moser only: mf_multiview's memory is unknown
        {"method": "moser", "preset": "smoke", "peak_rss_bytes": 500e6, "replay_bytes_per_row": 12344, "checkpoint_bytes": 4e6}],
        "logs": {"bytes_per_env_step": 1.5}}))
    code = ("import sys; from reproduce.cli import main; rc = main(sys.argv[1:]); "
            "bad = [m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules]; assert not bad, bad; sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code, *SWEEP, "--dry-run", "--bench", str(bench), "--workers", "2"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    # 1,200 env steps of budget train two whole 1,000-step walker episodes: the plan says 2,000 a run.
    assert "2 runs (0 done, 2 to do)" in text and "env steps: 4,000 in total, 4,000 to do" in text
    moser = next(line for line in text.splitlines() if line.strip().startswith("moser "))
    # moser: 1 run of 2,000 env steps: its 400 seed steps (smoke) collected without updates and its
    # evaluations (at step 0, at the first episode end past 600, i.e. 1,000, and at the end, 2,000: one
    # 1,000-step episode each) acting at 2 env steps per 20 ms: 3,400 / 100 = 34 s; the other 1,600 steps
    # at 50 steps/s = 32 s: 66 s = 0.0183 h on the CPU. The GPU row has no acting rate: 2,000 / 200 = 0.0028 h.
    # Memory: 500 MB measured + 1,002 replay rows (two episodes of 500 steps and their reset rows) x 12,344 B
    # = 512.4 MB. Disk: replay 1,002 x 1,000 B + two checkpoints of 4 MB + 2,000 env steps x 1.5 B of logs = 9.005 MB.
    assert moser.split()[-6:] == ["0.018", "0.003", "512", "MB", "9.01", "MB"], moser
    mf = next(line for line in text.splitlines() if line.strip().startswith("mf_multiview"))
    assert mf.split()[-4:] == ["-"] * 4, mf  # no benchmark, no footprint: nothing made up
    total = next(line for line in text.splitlines() if line.strip().startswith("total "))
    assert total.split()[-6:] == ["0.018+", "0.003+", "512", "MB+", "9.01", "MB+"], total  # '+': leaves mf_multiview out
    assert "local, 2 worker(s) x 1 torch thread(s)" in text and not (tmp_path / "runs").exists()
    fig7 = subprocess.run([sys.executable, "-m", "reproduce", "fig7", "--dry-run", "--profile", "paper", "--seeds", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert fig7.returncode == 0 and "[after runs/moser/quadruped_run/paper/default/seed0]" in fig7.stdout
    abl = subprocess.run([sys.executable, "-m", "reproduce", "ablation", "--remove", "amim", "--dry-run"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert abl.returncode == 0 and "8 runs (0 done, 8 to do)" in abl.stdout and "/-amim/seed0" in abl.stdout
    slurm = subprocess.run([sys.executable, "-m", "reproduce", *SWEEP, "--dry-run", "--backend", "slurm", "--gpus", "1"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert slurm.returncode == 0 and "slurm, 2 CPUs, 1 GPUs, 1440 min per job, 1 run(s) per job, folder runs/slurm/fig3" in slurm.stdout
    fig1 = subprocess.run([sys.executable, "-m", "reproduce", "fig1", "--dry-run", "--viewpoints", "side_close,behind"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert fig1.returncode == 0 and "3 runs (0 done, 3 to do)" in fig1.stdout, fig1.stderr
    assert "results/fig1/smoke/runs/behind_seed0   [after results/fig1/smoke/teacher]" in fig1.stdout


def test_collect_only_draws_unfinished_runs_and_trains_nothing(tmp_path: Path, capsys):
    from harness.trainer import EVAL_COLUMNS as header
    from reproduce.experiments import plan

    specs = plan("precision", "smoke", None, None, None, here=False)  # both runs, whatever this CPU computes
    finished = specs[0].run_dir(str(tmp_path / "runs"))
    for i, spec in enumerate(specs):  # the first finished, the others stopped midway
        run = Path(spec.run_dir(str(tmp_path / "runs")))
        run.mkdir(parents=True)
        with open(run / "eval.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            for step in (0, 600) if i else (0, 600, 1200):
                w.writerow([step, 10.0 * (i + 1) + step / 100, 1, 9, 11, 1, 3, 90, -45, 3, 90, -45, step / 10])
        if i == 0:
            (run / "DONE").write_text("")
    argv = ["precision", "--profile", "smoke", "--collect-only", "--runs", str(tmp_path / "runs"),
            "--results", str(tmp_path / "results"), "--figures", str(tmp_path / "figs")]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert f"{len(specs)} runs collected" in out and "(1 finished)" in out and "unfinished" in out
    assert str(finished) not in out.split("unfinished", 1)[1]
    with open(tmp_path / "results" / "precision.csv") as f:
        got = list(csv.DictReader(f))
    assert len(got) == 3 + 2 * (len(specs) - 1) and len(specs) >= 2
    assert (tmp_path / "figs" / "precision.png").exists()
    for spec in specs:  # nothing was trained: no lock, checkpoint or log appeared
        assert sorted(p.name for p in Path(spec.run_dir(str(tmp_path / "runs"))).iterdir()) in (
            ["DONE", "eval.csv"], ["eval.csv"])


@pytest.mark.parametrize("content", [None, "", "step,return\n"])
def test_a_finished_run_without_evaluations_is_not_called_done(tmp_path: Path, content):
    """DONE with a missing, 0-byte or header-only eval.csv: status says failed and names the file."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "DONE").write_text("2000\n")
    if content is not None:
        (run / "eval.csv").write_text(content)
    state = run_state(Job(str(run), "reproduce.sweep.jobs:train_run", budget=2000))
    assert state.status == "failed" and "eval.csv" in state.reason
    (run / "eval.csv").write_text("step,return\n0,1.5\n")
    assert run_state(Job(str(run), "reproduce.sweep.jobs:train_run", budget=2000)).status == "done"


@pytest.mark.parametrize("argv, message", [
    (["fig3", "--workers", "0", "--dry-run"], "--workers"), (["fig3", "--workers", "-2", "--dry-run"], "--workers"),
    (["fig3", "--threads-per-worker", "0", "--dry-run"], "--threads-per-worker"),
    (["fig3", "--backend", "slurm", "--time", "-5", "--dry-run"], "--time"),
    (["fig3", "--backend", "slurm", "--cpus", "0", "--dry-run"], "--cpus"),
    (["fig3", "--backend", "slurm", "--mem", "0", "--dry-run"], "--mem"),
])
def test_counts_below_their_minimum_are_refused(argv, message, capsys):
    from reproduce.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize("override", ["threads=-1", "seed=-3"])
def test_negative_seed_or_threads_are_refused_by_the_config(override):
    from harness.config import ConfigError
    from reproduce.registry import method_config

    with pytest.raises(ConfigError, match=override.split("=")[0]):
        method_config("moser", "smoke", [override])


def test_a_failed_run_keeps_its_rows_in_the_results(tmp_path: Path, capsys):
    """The shrink scenario: one run finished, one failed after two evaluations. The sweep's own
    collection keeps the failed run's rows (the results never shrink) and names it."""
    import argparse

    import pandas as pd

    from reproduce.hooks import TRAINER_RUNS, Request
    from reproduce.registry import RunSpec

    runs = [RunSpec("moser", "walker_walk", 0, "smoke"), RunSpec("moser", "walker_walk", 1, "smoke")]
    for run, marker in zip(runs, ("DONE", "FAILED")):
        d = Path(run.run_dir(str(tmp_path / "runs")))
        d.mkdir(parents=True)
        (d / "eval.csv").write_text("step,return\n0,1\n1000,2\n" + ("2000,3\n" if marker == "DONE" else ""))
        (d / marker).write_text("x\n")
    req = Request.from_args(argparse.Namespace(runs=str(tmp_path / "runs"), results=str(tmp_path / "results"),
                                               figures=str(tmp_path / "fig")))
    TRAINER_RUNS.collect("fig3", req, runs)
    tidy = pd.read_csv(tmp_path / "results" / "fig3.csv")
    assert sorted(tidy.groupby("seed")["step"].max().items()) == [(0, 2000), (1, 1000)]
    out = capsys.readouterr().out
    assert "failed, their rows kept" in out and "seed1" in out
    # Then seed 1's eval.csv is corrupted: the next collection names it and keeps its previous
    # rows (from the results CSV), and seed 0's new row arrives.
    d0, d1 = (Path(r.run_dir(str(tmp_path / "runs"))) for r in runs)
    (d1 / "eval.csv").write_bytes(b"step,return\n0,1\n1000,not-a-number\n")
    (d0 / "eval.csv").write_text("step,return\n0,1\n1000,2\n2000,3\n3000,4\n")
    TRAINER_RUNS.collect("fig3", req, runs)
    tidy = pd.read_csv(tmp_path / "results" / "fig3.csv")
    assert sorted(tidy.groupby("seed")["step"].max().items()) == [(0, 3000), (1, 1000)]
    assert tidy[tidy["seed"] == 1]["return"].tolist() == [1.0, 2.0]  # the rows it had, not the corrupt ones
    err = capsys.readouterr().err
    assert f"{d1 / 'eval.csv'}" in err and "previous rows" in err


def test_a_sweep_with_an_unwritable_results_folder_stops_before_training(tmp_path: Path, capsys):
    (tmp_path / "a_file").write_text("x")
    argv = ["fig3", "--tasks", "walker_walk", "--methods", "moser", "--runs", str(tmp_path / "runs"),
            "--results", str(tmp_path / "a_file" / "results"), "--no-progress"]
    assert cli.main(argv) == 2
    assert "cannot write to" in capsys.readouterr().err and not (tmp_path / "runs").exists()


def test_device_cuda_without_cuda_is_refused_by_the_config(monkeypatch):
    import torch

    from harness.config import ConfigError
    from reproduce.registry import method_config

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError, match="no CUDA device"):
        method_config("moser", "smoke", ["device=cuda"])
    assert method_config("moser", "smoke", ["device=cpu"]).device == "cpu"
