"""DeepMind Control Suite tasks as dm_env environments for the camera env (imports dm_control)."""
from __future__ import annotations

from harness.envs.tasks import TaskSpec


def load_dmc(spec: TaskSpec, seed: int):
    """The dm_control.suite env of `spec`, seeded with `seed` (the suite's task_kwargs random).

    The suite ends its episodes itself after 1000 control steps, which is exactly
    spec.episode_steps agent steps at action repeat 2; the camera env also counts agent steps.
    """
    from dm_control import suite

    env = suite.load(spec.domain, spec.task, task_kwargs={"random": seed})
    if env.physics.model.opt.timestep <= 0:  # pragma: no cover - defensive
        raise RuntimeError(f"{spec.name}: bad physics timestep")
    return env


def reseed_dmc(env, seed: int) -> None:
    """Reseed the suite task's RandomState in place (it draws the initial state at reset)."""
    env.task.random.seed(seed)


def substeps_dmc(env) -> int:
    """MuJoCo steps per control step."""
    return int(env._n_sub_steps)  # noqa: SLF001 - the suite exposes no public accessor
