"""A plugin that adds a task and an experiment beside the toy method (docs/extending.md).

`REPRODUCE_PLUGINS=toy_experiment reproduce toy_exp --profile smoke` plans, trains, collects and
draws it like any experiment of the paper; nothing in the core names it.
"""
from __future__ import annotations

from pathlib import Path

import toy_method  # noqa: F401 - registers toy_random, the method this experiment trains
from harness.envs.tasks import TASKS, TaskSpec, register_task
from reproduce.experiments import Cell, ExperimentSpec, register_experiment

register_task(TaskSpec(**{**vars(TASKS["reacher_easy"]), "name": "reacher_near", "start_pose": (0.8, 90.0, -45.0),
                          "notes": "a plugin's task: reacher easy with the camera starting nearer"}))


def draw_toy(frame, out: Path, opts) -> list[Path]:
    """The experiment's drawer: one CSV of the last evaluation per run; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "toy_exp.csv"
    frame.groupby(["method", "task", "seed"])["return"].last().reset_index().to_csv(path, index=False)
    return [path]


register_experiment(ExperimentSpec("toy_exp", "Toy (plugin)", "the toy method on a plugin's task",
                                   cells=(Cell(("toy_random",), ("reacher_near",)),), drawer="toy_experiment:draw_toy",
                                   paper="no counterpart: docs/extending.md's example"))
