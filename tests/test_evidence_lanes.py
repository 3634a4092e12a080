"""scripts/evidence_lanes.sh, the background lanes that train the claims' evidence runs: driven in a
copy of its folder layout with a stand-in `.venv/bin/reproduce`, so each test runs in a second.
What they guard: a broken install stops a lane instead of marking every queued run failed, a run
that fails is skipped and the next one taken, a finished run reaches results/evidence (a MOSER run
re-scored at the start pose first), and a longer record already in git is never overwritten by a run
restarted on a new machine."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "evidence_lanes.sh"

# The stand-in reads its --seed and --run-dir; seed 7 dies before saving a config (an import error),
# seed 8 saves its config then fails (a real run's crash), any other seed finishes with two evaluations.
# `rescore RUN` writes RUN/rescore.csv, except for a seed-9 run, whose rescore fails.
FAKE_REPRODUCE = """#!/usr/bin/env bash
if [ "$1" = rescore ]; then
  case "$2" in *seed9) echo "reproduce rescore: no checkpoint in $2" >&2; exit 2;; esac
  printf 'protocol,step,return\\nlearned,10000,2.0\\nstart,10000,1.5\\n' > "$2/rescore.csv"; exit 0
fi
seed=""; dir=""
while [ $# -gt 0 ]; do case "$1" in --seed) seed=$2; shift;; --run-dir) dir=$2; shift;; esac; shift; done
if [ "$seed" = 7 ]; then echo "ModuleNotFoundError: No module named 'torch'" >&2; exit 1; fi
echo '{}' > "$dir/config.json"
if [ "$seed" = 8 ]; then echo "RuntimeError: the critic diverged" >&2; exit 1; fi
printf 'step,return\\n0,1.0\\n10000,2.0\\n' > "$dir/eval.csv"; touch "$dir/DONE"
"""


def _layout(tmp_path: Path, queue: str, reproduce: str | None = FAKE_REPRODUCE) -> Path:
    root = tmp_path / "repo"
    (root / "scripts").mkdir(parents=True)
    shutil.copy(SCRIPT, root / "scripts" / SCRIPT.name)
    (root / "scripts" / "evidence_queue.txt").write_text("# method task variant seed overrides\n" + queue)
    if reproduce is not None:
        exe = root / ".venv" / "bin" / "reproduce"
        exe.parent.mkdir(parents=True)
        exe.write_text(reproduce)
        exe.chmod(0o755)
    return root


def _lanes(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, EVIDENCE_RUNS=str(root / "runs"))
    return subprocess.run(["bash", str(root / "scripts" / SCRIPT.name), *args], cwd=root, env=env,
                          capture_output=True, text=True, timeout=60)


def _status(root: Path) -> list[str]:
    return [" ".join(line.split()) for line in _lanes(root, "status").stdout.splitlines()]


def test_start_without_an_install_says_so_in_one_line_and_touches_nothing(tmp_path):
    root = _layout(tmp_path, "moser walker_walk default 0\n", reproduce=None)
    done = _lanes(root, "start")
    assert done.returncode == 1
    assert done.stdout.strip().splitlines() == [
        "evidence lanes: .venv/bin/reproduce is missing: run 'bash scripts/setup.sh' first"]
    assert not (root / "runs").exists() and not (root / "logs").exists()


def test_a_harness_that_cannot_start_stops_the_lane_and_leaves_the_queue_queued(tmp_path):
    root = _layout(tmp_path, "moser walker_walk default 7\nmoser walker_walk default 0\n")
    done = _lanes(root, "_lane", "laneX")
    assert done.returncode == 1
    assert "stopped: reproduce did not start (ModuleNotFoundError: No module named 'torch')" in done.stdout
    # Neither run is marked failed, and the second one was not attempted: a fixed install runs both.
    assert _status(root) == ["moser walker_walk default seed 7 queued", "moser walker_walk default seed 0 queued"]
    assert not (root / "runs/moser/walker_walk/small/default/seed0").exists()


def test_a_failed_run_is_marked_and_skipped_and_the_next_one_reaches_results(tmp_path):
    root = _layout(tmp_path, "drqv2 walker_walk default 8\ndrqv2 walker_walk default 1 lr=1e-3\n")
    done = _lanes(root, "_lane", "laneX")
    assert done.returncode == 0, done.stdout + done.stderr
    failed = root / "runs/drqv2/walker_walk/small/default/seed8"
    assert (failed / ".lane.failed").exists()
    assert "RuntimeError: the critic diverged" in (failed / "log.txt").read_text()
    kept = root / "results/evidence/drqv2/walker_walk/small/default/seed1"
    assert (kept / "DONE").exists() and (kept / "config.json").exists()
    assert (kept / "eval.csv").read_text().splitlines()[-1] == "10000,2.0"
    assert _status(root) == [f"drqv2 walker_walk default seed 8 failed ({failed}/log.txt)",
                             "drqv2 walker_walk default seed 1 done"]
    # A second pass has nothing left to take: the failed run is not retried, the done one not rerun.
    again = _lanes(root, "_lane", "laneX")
    assert again.stdout.strip().endswith("laneX: queue empty")


def test_a_run_restarted_on_a_new_machine_keeps_the_longer_record_in_git(tmp_path):
    root = _layout(tmp_path, "dreamerv2 walker_walk startpose 2 camera.pose=3,90,-45\n")
    record = root / "results/evidence/dreamerv2/walker_walk/small/startpose/seed2"
    record.mkdir(parents=True)
    longer = "step,return\n0,1\n10000,2\n20000,3\n30000,4\n"
    (record / "eval.csv").write_text(longer)
    (record / "log.txt").write_text("the first machine's log\n")
    run = root / "runs/dreamerv2/walker_walk/small/startpose/seed2"
    run.mkdir(parents=True)
    (run / "config.json").write_text("{}")
    (run / "eval.csv").write_text("step,return\n0,1\n")
    (run / "log.txt").write_text("the new machine's log\n")
    done = _lanes(root, "sync")
    assert "kept" in done.stdout
    assert (record / "eval.csv").read_text() == longer
    assert (record / "log.txt").read_text() == "the first machine's log\n"


def test_a_restarted_run_says_it_starts_from_zero_beside_the_record_in_git(tmp_path):
    root = _layout(tmp_path, "moser walker_walk default 0\n")
    record = root / "results/evidence/moser/walker_walk/small/default/seed0"
    record.mkdir(parents=True)
    (record / "eval.csv").write_text("step,return\n0,1\n60000,9\n")
    done = _lanes(root, "_lane", "laneX")
    assert ("no checkpoint on this machine: starting from step 0 (the record in git reached step 60000 "
            "and stays until this run passes it)") in done.stdout


def test_a_drained_lane_takes_no_new_run_and_start_clears_the_drain(tmp_path):
    root = _layout(tmp_path, "moser walker_walk default 0\n")
    assert _lanes(root, "drain").returncode == 0
    done = _lanes(root, "_lane", "laneX")
    assert done.returncode == 0 and "laneX: drained (logs/lanes.drain): takes no more runs" in done.stdout
    assert _status(root) == ["moser walker_walk default seed 0 queued"]
    _lanes(root, "start", "1")  # clears the drain; its lane runs the stand-in to the end
    for _ in range(100):
        if _status(root) == ["moser walker_walk default seed 0 done"]:
            break
        time.sleep(0.1)
    assert _status(root) == ["moser walker_walk default seed 0 done"]
    assert not (root / "logs/lanes.drain").exists()


def test_a_finished_moser_run_is_rescored_before_its_record_is_copied_and_others_are_not(tmp_path):
    root = _layout(tmp_path, "moser reacher_easy default 0\ndreamerv2 reacher_easy startpose 0 camera.pose=1,90,-45\n")
    done = _lanes(root, "_lane", "laneX")
    assert done.returncode == 0, done.stdout + done.stderr
    kept = root / "results/evidence/moser/reacher_easy/small/default/seed0/rescore.csv"
    assert kept.read_text().splitlines() == ["protocol,step,return", "learned,10000,2.0", "start,10000,1.5"]
    assert "rescored" in done.stdout
    # DreamerV2's camera never moves: both protocols would score the same episodes, so it is not rescored.
    assert not (root / "runs/dreamerv2/reacher_easy/small/startpose/seed0/rescore.csv").exists()
    assert _status(root) == ["moser reacher_easy default seed 0 done", "dreamerv2 reacher_easy startpose seed 0 done"]


def test_a_rescore_that_fails_leaves_the_run_done_its_record_copied_and_the_lane_going(tmp_path):
    root = _layout(tmp_path, "moser reacher_easy default 9\nmoser reacher_easy default 0\n")
    done = _lanes(root, "_lane", "laneX")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "rescore of" in done.stdout and "(reproduce rescore: no checkpoint in" in done.stdout
    assert "the run stays done" in done.stdout
    kept = root / "results/evidence/moser/reacher_easy/small/default/seed9"
    assert (kept / "DONE").exists() and not (kept / "rescore.csv").exists()
    assert _status(root) == ["moser reacher_easy default seed 9 done", "moser reacher_easy default seed 0 done"]


def test_rescore_takes_the_finished_moser_runs_here_that_lack_one_and_copies_them(tmp_path):
    root = _layout(tmp_path, "moser reacher_easy default 0\nmoser reacher_easy default 1\n"
                             "moser reacher_easy default 2\ndreamerv2 reacher_easy startpose 0\n")
    runs = root / "runs"
    for rel, done in [("moser/reacher_easy/small/default/seed0", True), ("moser/reacher_easy/small/default/seed1", False),
                      ("moser/reacher_easy/small/default/seed2", True), ("dreamerv2/reacher_easy/small/startpose/seed0", True)]:
        (runs / rel).mkdir(parents=True)
        (runs / rel / "config.json").write_text("{}")
        if done:
            (runs / rel / "DONE").touch()
    (runs / "moser/reacher_easy/small/default/seed2/rescore.csv").write_text("protocol,step,return\nstart,9,9\n")
    done = _lanes(root, "rescore")
    assert done.returncode == 0, done.stdout + done.stderr
    kept = root / "results/evidence/moser/reacher_easy/small/default/seed0/rescore.csv"
    assert kept.read_text().splitlines()[-1] == "start,10000,1.5"
    assert not (runs / "moser/reacher_easy/small/default/seed1/rescore.csv").exists()  # still training
    assert (runs / "moser/reacher_easy/small/default/seed2/rescore.csv").read_text().endswith("start,9,9\n")  # has one
    assert not (runs / "dreamerv2/reacher_easy/small/startpose/seed0/rescore.csv").exists()
    assert done.stdout.count("rescored") == 1
