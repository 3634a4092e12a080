"""docs/extending.md's how-tos, each done here without editing a core file: a new method (trained
through `reproduce train`), a new task, a new experiment and a new analysis."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = Path(__file__).resolve().parent / "plugins"
CORE = ("harness", "moser", "baselines", "reproduce")


def _plugin_env() -> dict[str, str]:
    path = os.pathsep.join([str(PLUGINS), str(ROOT), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "REPRODUCE_PLUGINS": "toy_method", "PYTHONPATH": path}


def _reproduce(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "reproduce", *args], capture_output=True, text=True, timeout=600,
                          env=_plugin_env(), cwd=ROOT)
    if check:
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return done


def test_the_core_does_not_know_the_toy_method():
    hits = [str(p) for d in CORE for p in (ROOT / d).rglob("*.py") if "toy_" in p.read_text()]
    assert not hits, f"core files name the test-only method: {hits}"


def test_a_method_from_a_test_only_module_trains_through_reproduce_train(tmp_path):
    """One registry entry in tests/plugins/toy_method.py; `reproduce list`, `train` and its
    analysis command all see it; its override, metric and checkpoint go through the harness."""
    listing = _reproduce("list")
    assert "toy_random" in listing.stdout and "Toy (random)" in listing.stdout
    run = tmp_path / "toy"
    _reproduce("train", "--method", "toy_random", "--task", "reacher_easy", "--preset", "smoke", "--run-dir", str(run),
               "motor_scale=0.5")
    assert (run / "DONE").exists()
    with open(run / "eval.csv", newline="") as fh:
        evals = list(csv.DictReader(fh))
    assert [int(r["step"]) for r in evals] == [0, 1000]  # evaluations fall on episode ends (1000 env steps)
    with open(run / "train.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # The agent's own metric reached train.csv: mean |U(-0.5, 0.5)| = 0.25 (reacher: 2 motor dims x
    # 500 agent steps per episode at action repeat 2, so the mean's standard error is about 0.005).
    means = [float(r["toy_action_mean"]) for r in rows]
    assert len(means) == 1 and abs(means[0] - 0.25) < 0.03, means
    # Its analysis reads the run through RunDir and harness.checkpoint: 1 episode = 501 replay rows
    # (the reset frame and 500 agent steps).
    summary = _reproduce("toy_summary", str(run)).stdout.strip()
    assert summary == f"done return={float(evals[-1]['return']):.3f} replay_rows=501 env_steps=1000", summary
    # Rerun: the trainer finds DONE and changes nothing.
    before = (run / "eval.csv").read_bytes()
    again = _reproduce("train", "--method", "toy_random", "--task", "reacher_easy", "--preset", "smoke",
                       "--run-dir", str(run), "motor_scale=0.5")
    assert "already finished" in again.stdout and (run / "eval.csv").read_bytes() == before
    # Its config checks itself (ToyConfig.check, chained to the run-level checks): one line, exit 2.
    bad = _reproduce("train", "--method", "toy_random", "--preset", "smoke", "--run-dir", str(tmp_path / "b"),
                     "motor_scale=2", check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert bad.stderr.startswith("reproduce train: motor_scale must be in (0, 1], got 2")
    bad = _reproduce("train", "--method", "toy_random", "--preset", "smoke", "--run-dir", str(tmp_path / "c"),
                     "eval_episodes=0", check=False)
    assert bad.returncode == 2 and "eval_episodes must be >= 1" in bad.stderr


def test_an_agent_missing_part_of_the_contract_is_refused_by_name(tmp_path):
    from harness.agent import AgentContractError
    from harness.trainer import Trainer
    from reproduce.registry import method_config

    class NoRestore:
        replay, updates, metrics = None, 0, ()

        def __getattr__(self, name):
            if name in ("begin_episode", "begin_evaluation", "act", "observe", "end_episode", "train", "checkpoint"):
                return lambda *a, **k: None
            raise AttributeError(name)

    def build_incomplete(ctx):
        assert ctx.motor_dim == 2 and ctx.pixel_shape == (3, 64, 64) and ctx.env_variant == "fixed"
        return NoRestore()

    cfg = method_config("drq", "smoke", task="reacher_easy")
    with pytest.raises(AgentContractError, match=r"build_incomplete built a NoRestore that lacks restore"):
        Trainer(cfg, tmp_path / "run", build_incomplete, env_variant="fixed", quiet=True)
    # The failed start left the directory reusable: its lock is released and no checkpoint exists.
    from harness.rundir import RunDir

    assert not RunDir(tmp_path / "run").lock_held() and not RunDir(tmp_path / "run").has_checkpoint()


def test_a_new_task_registered_renders_steps_and_configures(monkeypatch):
    from harness.envs import TASKS, make_env
    from harness.envs.tasks import PAPER_BOUNDS, TaskSpec, register_task, paper_tasks
    from reproduce.registry import method_config

    monkeypatch.setattr("harness.envs.tasks.TASKS", dict(TASKS))  # registered for this test only
    import harness.envs.tasks as tasks_module

    spec = register_task(TaskSpec(
        name="walker_stand_far", domain="walker", task="stand", suite="dmc", motor_dim=6, sensor_every=5,
        sensor_scale=1.0, bounds=PAPER_BOUNDS, start_pose=(6.0, 90.0, -20.0), lookat="torso", control_steps=1000,
        control_timestep=0.025, notes="a test task: walker stand, seen from far"))
    assert tasks_module.TASKS["walker_stand_far"] is spec
    assert "walker_stand_far" not in paper_tasks("dmc")  # a new task joins no paper figure
    with pytest.raises(ValueError, match="one of the paper's"):
        register_task(TaskSpec(**{**vars(spec), "name": "walker_walk"}))
    assert method_config("moser", "smoke", task="walker_stand_far").task == "walker_stand_far"
    env = make_env("walker_stand_far", "active", seed=0, render_quality="fast")
    try:
        obs, info = env.reset(seed=0)
        assert obs["pixels"].shape == (3, 64, 64) and tuple(info["camera_pose"]) == (6.0, 90.0, -20.0)
        action = np.zeros(env.action_space.shape, np.float32)
        action[-3] = 1.0  # one sensory step of +1 distance (scale 1): d 6 -> 7, applied once in k=5 steps
        for _ in range(5):
            obs, *_ , info = env.step(action)
        assert info["camera_pose"][0] == pytest.approx(7.0)
    finally:
        env.close()


def draw_toy(frame, out: Path, opts) -> list[Path]:
    """A new experiment's drawer: one CSV of the last evaluation per run."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "toy_exp.csv"
    frame.groupby(["method", "task", "seed"])["return"].last().reset_index().to_csv(path, index=False)
    return [path]


def test_a_new_experiment_registered_plans_and_draws(monkeypatch, tmp_path, capsys):
    import pandas as pd

    from reproduce import cli, experiments
    from reproduce.figures import draw as plots
    from reproduce.experiments import Cell, ExperimentSpec, register_experiment

    monkeypatch.setitem(experiments.EXPERIMENTS, "toy_exp", None)  # the key is removed again after the test
    del experiments.EXPERIMENTS["toy_exp"]
    register_experiment(ExperimentSpec("toy_exp", "Toy", "MOSER and DrQ on reacher_easy",
                                       cells=(Cell(("moser", "drq"), ("reacher_easy",)),), drawer="test_extending:draw_toy",
                                       paper="no counterpart: the how-to's example"))
    runs = experiments.plan("toy_exp", "smoke", seeds=2)
    assert [(r.method, r.seed) for r in runs] == [("moser", 0), ("moser", 1), ("drq", 0), ("drq", 1)]
    assert cli.main(["toy_exp", "--profile", "smoke", "--seeds", "2", "--dry-run", "--runs", str(tmp_path)]) == 0
    assert "4 runs" in capsys.readouterr().out
    frame = pd.DataFrame({"experiment": "toy_exp", "method": ["moser", "moser"], "variant": "", "task": "reacher_easy",
                          "seed": 0, "step": [0, 1000], "return": [1.0, 7.5]})
    paths = plots.draw("toy_exp", frame, tmp_path / "figs")
    assert pd.read_csv(paths[0])["return"].tolist() == [7.5]
    with pytest.raises(experiments.ExperimentError, match="unknown method 'nope'"):
        register_experiment(ExperimentSpec("bad", "Bad", "", cells=(Cell(("nope",), ("reacher_easy",)),)))
