"""Plugins through the entry points, each in a fresh process as a user runs them: a plugin module
that registers a method, a task and an experiment (tests/plugins/toy_experiment.py) is seen by
`reproduce list`, plans, trains in a sweep worker, is collected, drawn and watched; the Python API
sees it too; a plugin that raises is one line naming it."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = Path(__file__).resolve().parent / "plugins"


def _run(*args: str, plugins: str = "toy_experiment", python: tuple[str, ...] = ("-m", "reproduce")):
    path = os.pathsep.join([str(PLUGINS), str(ROOT), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "REPRODUCE_PLUGINS": plugins, "PYTHONPATH": path}
    env.pop("REPRODUCE_DEBUG", None)
    return subprocess.run([sys.executable, *python, *args], capture_output=True, text=True, timeout=900, env=env,
                          cwd=ROOT)


def _ok(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return done.stdout


def test_a_plugin_experiment_lists_plans_trains_draws_and_shows_its_status(tmp_path):
    runs, results, figures = tmp_path / "runs", tmp_path / "results", tmp_path / "figures"
    listing = _ok(_run("list"))
    assert "toy_random" in listing and "reacher_near" in listing and "toy_exp" in listing
    plan = _ok(_run("toy_exp", "--profile", "smoke", "--dry-run", "--runs", str(runs)))
    assert "1 runs" in plan or "1 run" in plan, plan
    sweep = _ok(_run("toy_exp", "--profile", "smoke", "--runs", str(runs), "--results", str(results),
                     "--figures", str(figures), "--no-progress"))
    run = runs / "toy_random" / "reacher_near" / "smoke" / "default" / "seed0"
    assert (run / "DONE").exists(), sweep
    with open(results / "toy_exp.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["task"] for r in rows} == {"reacher_near"} and [int(r["step"]) for r in rows] == [0, 1000]
    with open(run / "train.csv", newline="") as fh:  # the trainer's columns and the agent's one metric, no other's
        header = next(csv.reader(fh))
    assert "toy_action_mean" in header and "sensor_alpha" not in header and "r_amim" not in header, header
    drawn = _ok(_run("plot", "toy_exp", "--from", str(results), "--out", str(tmp_path / "plots")))
    assert (tmp_path / "plots" / "toy_exp.csv").exists(), drawn
    status = _ok(_run("status", "toy_exp", "--runs", str(runs)))
    assert "1 runs: 1 done" in status, status
    api = _ok(_run("-c", "import reproduce; print(sorted(set(reproduce.EXPERIMENTS) & {'toy_exp'}), "
                         "'toy_random' in reproduce.METHODS, 'reacher_near' in reproduce.TASKS)", python=()))
    assert api.split() == ["['toy_exp']", "True", "True"], api


def test_a_plugin_that_raises_is_one_line_naming_it():
    for args in (("list",), ("toy_exp", "--dry-run"), ("status",)):
        done = _run(*args, plugins="toy_experiment,broken_plugin")
        assert done.returncode == 2, done.stdout + done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "plugin module 'broken_plugin'" in lines[0], done.stderr
        assert "this plugin is broken on purpose" in lines[0] and "Traceback" not in done.stderr
