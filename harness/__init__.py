"""The shared harness of moser-repro: what every method of the paper's comparisons stands on.

    harness.envs      camera-controllable dm_control envs (active, fixed, multiview, fovea)
    harness.trainer   the one training loop, with resume, evaluation and CSV logs
    harness.config    run-level configs, presets, dotted overrides and their checks
    harness.replay    the sequence replay of uint8 frames, checkpointed in chunks
    harness.sac       the one soft actor-critic (MOSER's sensory policy, the DrQ family, SUGARL)
    harness.nets      encoders, decoders and MLPs
    harness.rundir    the run directory's files: atomic writes, CSV logs, env.json, and their one reader
    harness.precision bf16 / fp32 arithmetic, decided in one place
    harness.mine      MINE mutual-information estimates (Fig. 1, viewmaps)
    harness.loggers   loggers beside the CSVs: the interface and its TensorBoard backend
    harness.timing, harness.malloc   profiling sections and the allocator setting

It knows no method and imports none: moser/ (the method) and baselines/ stand on it, reproduce/
on all three (docs/extending.md; pyproject's import-linter contracts hold the layers).
"""
from __future__ import annotations

import importlib

# The most used names, imported on first use: `import harness` stays free of torch and dm_control.
_API = {
    "make_env": "harness.envs:make_env", "get_task": "harness.envs:get_task", "TASKS": "harness.envs:TASKS",
    "RunConfig": "harness.config:RunConfig", "ConfigError": "harness.config:ConfigError",
    "build_config": "harness.config:build_config", "from_dict": "harness.config:from_dict",
    "Trainer": "harness.trainer:Trainer", "train": "harness.trainer:train",
    "Logger": "harness.loggers:Logger",
}
__all__ = list(_API)


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'harness' has no attribute {name!r}")
    module, _, attr = _API[name].partition(":")
    return getattr(importlib.import_module(module), attr)
