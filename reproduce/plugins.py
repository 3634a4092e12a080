"""Plugin modules: code from outside this project that registers methods, tasks, experiments and
commands (docs/extending.md).

A plugin is a module named in $REPRODUCE_PLUGINS (comma-separated) or in the `moser_repro.plugins`
entry-point group. `load_plugins` imports them once per process, after the registries they extend
(reproduce.registry, reproduce.experiments, harness.envs.tasks) are fully imported, so a plugin may
import any of them. The entry points call it: the command line (reproduce/cli.py), every sweep
job (reproduce/sweep/jobs.py execute: local workers and SLURM tasks alike) and the Python API
(`from reproduce import METHODS`). No registry module imports plugins itself: a plugin importing a
registry that is still being imported would see it half-built.
"""
from __future__ import annotations

import importlib
import os

PLUGINS_ENV = "REPRODUCE_PLUGINS"
PLUGIN_GROUP = "moser_repro.plugins"

_loaded: list[str] | None = None  # the modules imported by the first successful call


class PluginError(RuntimeError):
    """A plugin module that cannot be imported or raised while it registered itself."""


def plugin_names() -> list[str]:
    """The plugin modules named in $REPRODUCE_PLUGINS, then those of the entry-point group."""
    from importlib import metadata

    names = [n.strip() for n in os.environ.get(PLUGINS_ENV, "").split(",") if n.strip()]
    names += [ep.value.partition(":")[0] for ep in metadata.entry_points(group=PLUGIN_GROUP)]
    return list(dict.fromkeys(names))


def load_plugins() -> list[str]:
    """Import every plugin module once (later calls return the same names and import nothing);
    returns the module names. A plugin that fails raises PluginError naming it, and a later call
    tries again."""
    global _loaded
    if _loaded is not None:
        return list(_loaded)
    import reproduce.experiments  # noqa: F401 - the registries a plugin extends, whole before it runs
    import reproduce.registry  # noqa: F401

    names = plugin_names()
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as err:  # noqa: BLE001 - any failure of a plugin is reported as that plugin's
            raise PluginError(f"plugin module {name!r} ({PLUGINS_ENV} or the {PLUGIN_GROUP} entry points) failed to "
                              f"load: {type(err).__name__}: {err}") from err
    _loaded = names
    return list(names)
