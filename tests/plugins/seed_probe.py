"""A probe plugin for the sweep (tests/test_seams_calls.py): loaded by every sweep worker
(reproduce.sweep.jobs.execute loads $REPRODUCE_PLUGINS), it puts a recorder in place of the trainer
that train_run calls, so a test sees the config each worker really built without training it.

The recorder writes <run_dir>/probe.json (the method, task and seed of the config) and DONE.
"""
from __future__ import annotations

import json
from pathlib import Path

import reproduce.sweep.jobs as jobs
from harness.rundir import RunDir


def record(method: str, cfg, run_dir, quiet: bool = False) -> dict:
    """What train_run handed the trainer, in <run_dir>/probe.json; the run marked done."""
    Path(run_dir, "probe.json").write_text(json.dumps({"method": method, "task": cfg.task, "seed": cfg.seed}))
    RunDir(run_dir).mark_done(0)
    return {}


jobs.run_method = record
