"""moser-repro's commands (`reproduce`, reproduce/cli.py) and its Python API (docs/api.md).

    from reproduce import make_env, method_config, run_method, read_run, plan, collect, read_results, draw

The names are the ones the commands use, re-exported here and imported on first use, so
`import reproduce` (and every `reproduce` command) stays free of torch and dm_control.
"""
from __future__ import annotations

import importlib

_API = {
    "make_env": "harness.envs:make_env", "get_task": "harness.envs:get_task", "TASKS": "harness.envs:TASKS",
    "env_id": "harness.envs:env_id",
    "METHODS": "reproduce.registry:METHODS", "get_method": "reproduce.registry:get_method",
    "method_config": "reproduce.registry:method_config", "method_agent": "reproduce.registry:method_agent",
    "RunSpec": "reproduce.registry:RunSpec", "run_method": "reproduce.registry:run_method",
    "read_run": "reproduce.results.collect:read_run", "plan": "reproduce.experiments:plan",
    "EXPERIMENTS": "reproduce.experiments:EXPERIMENTS", "collect": "reproduce.results.collect:collect",
    "gather": "reproduce.results.collect:gather", "read_results": "reproduce.results.collect:read_results",
    "load_frame": "reproduce.figures.draw:load_frame", "draw": "reproduce.figures.draw:draw",
}
__all__ = [*_API, "__version__"]


def version() -> str:
    """The installed moser-repro's version (package metadata), else the source tree's pyproject.toml."""
    from importlib import metadata

    try:
        return metadata.version("moser-repro")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        import tomllib
        from pathlib import Path

        with open(Path(__file__).resolve().parents[1] / "pyproject.toml", "rb") as fh:
            return tomllib.load(fh)["project"]["version"]


def __getattr__(name: str):
    if name == "__version__":
        return version()
    if name not in _API:
        raise AttributeError(f"module 'reproduce' has no attribute {name!r}")
    from reproduce.plugins import load_plugins

    load_plugins()  # the API sees plugins' methods, tasks and experiments as the commands do
    module, _, attr = _API[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
