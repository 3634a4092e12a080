"""Gymnasium ids of the camera envs: `moser/<Task>-<variant>-v0`, one per task and variant.

    import gymnasium, harness.envs                    # importing harness.envs registers the ids
    env = gymnasium.make("moser/WalkerWalk-active-v0", seed=0, render_quality="fast")
    env = gymnasium.make("harness.envs:moser/CheetahRun-fixed-v0")   # gymnasium imports the module

Every id's entry point is harness.envs.make_env with (task, variant) bound; gymnasium.make's
keyword arguments are make_env's (seed, render_quality, action_format="dict", ...), so
`gymnasium.make(id, **kw).unwrapped` is the env `make_env(task, variant, **kw)` builds. The paper's
tasks are registered on import; register_envs(["cartpole_swingup", ...]) adds suite tasks that
are not in the paper. The list is in docs/envs.md.
"""
from __future__ import annotations

from harness.envs.tasks import TASKS, get_task

NAMESPACE = "moser"
VARIANTS = ("active", "fixed", "multiview", "fovea")
VERSION = 0


def check_variant(variant: str) -> None:
    """ValueError naming every env variant (fovea included) unless `variant` is one."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}; got {variant!r}")


def env_id(task: str, variant: str) -> str:
    """The gymnasium id of (task, variant): walker_walk, active -> 'moser/WalkerWalk-active-v0'."""
    check_variant(variant)
    camel = "".join(part[:1].upper() + part[1:] for part in task.split("_"))
    return f"{NAMESPACE}/{camel}-{variant}-v{VERSION}"


def register_envs(tasks=None) -> list[str]:
    """Register every variant of `tasks` (task names; default the paper's TASKS) with gymnasium and
    return their ids. Registering an id twice is a no-op; an unknown task raises UnknownTaskError."""
    import gymnasium

    ids = []
    for name in TASKS if tasks is None else tasks:
        spec = get_task(name)  # a non-paper name is checked (and its facts cached) now, not at make()
        for variant in VARIANTS:
            ident = env_id(spec.name, variant)
            if ident not in gymnasium.registry:
                # The env truncates its own episodes (spec.episode_steps); no TimeLimit wrapper on top.
                gymnasium.register(ident, entry_point="harness.envs:make_env",
                                   kwargs={"task": spec.name, "variant": variant})
            ids.append(ident)
    return ids


def registered_ids() -> list[str]:
    """Every moser/ id gymnasium knows now, sorted."""
    import gymnasium

    return sorted(i for i in gymnasium.registry if i.startswith(NAMESPACE + "/"))
