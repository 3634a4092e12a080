"""The dm_control suite as the camera env layer sees it: its task names and, for one task, the
facts a TaskSpec needs (motor size, timing, what to look at). Imports dm_control, inside its
functions only, so harness.envs.tasks can call it lazily for tasks that are not in the paper.

Look-at rule (a task's own idea of what to watch), first match wins:
    1. a camera aimed at a body (MuJoCo mode targetbody / targetbodycom): that body's position
       (or the centre of mass of its subtree);
    2. a camera that follows a body (mode track / trackcom): the same for that body (trackcom on
       the world body follows the centre of mass of everything that moves);
    3. none: the model's centre at rest (`stat.center`, the release's initial look-at), fixed.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

NO_FIXED_LENGTH = ("lqr",)
"""Suite domains whose episodes never end (time limit infinity): the camera env needs a length."""

# mjtCamLight: 0 fixed, 1 track, 2 trackcom, 3 targetbody, 4 targetbodycom.
_TRACK, _TRACKCOM, _TARGET, _TARGETCOM = 1, 2, 3, 4


@dataclass(frozen=True)
class SuiteFacts:
    """What one suite task's model says, for building its TaskSpec."""

    domain: str
    task: str
    motor_dim: int
    control_timestep: float
    control_steps: int
    lookat: str | tuple[float, float, float]
    """'body:NAME', 'com:NAME' or a fixed world point (the look-at rule of the module docstring)."""
    lookat_source: str
    """Where the look-at came from, in words (kept in the TaskSpec's notes)."""
    cameras: int


@functools.cache
def suite_names() -> dict[str, tuple[str, str]]:
    """Every usable suite task as '<domain>_<task>' -> (domain, task), in the suite's order."""
    from dm_control import suite

    return {f"{d}_{t}": (d, t) for d, t in suite.ALL_TASKS if d not in NO_FIXED_LENGTH}


def choose_lookat(model) -> tuple[str | tuple[float, float, float], str]:
    """(look-at, where it came from) for a MuJoCo model (mujoco.MjModel), by the module's rule."""
    modes = [int(model.cam_mode[i]) for i in range(model.ncam)]
    for i, mode in enumerate(modes):
        if mode in (_TARGET, _TARGETCOM):
            body = model.body(int(model.cam_targetbodyid[i])).name
            kind = "com" if mode == _TARGETCOM else "body"
            return f"{kind}:{body}", f"camera {model.cam(i).name!r} aims at body {body!r}"
    for i, mode in enumerate(modes):
        if mode in (_TRACK, _TRACKCOM):
            body = model.body(int(model.cam_bodyid[i])).name
            what = "the moving bodies" if int(model.cam_bodyid[i]) == 0 else f"body {body!r}"
            kind = "com" if mode == _TRACKCOM else "body"
            return f"{kind}:{body}", f"camera {model.cam(i).name!r} follows {what}"
    centre = tuple(round(float(x), 4) for x in model.stat.center)
    return centre, "no tracking camera: the model's centre at rest (stat.center), fixed"


@functools.cache
def suite_facts(name: str) -> SuiteFacts:
    """The SuiteFacts of suite task `name` ('<domain>_<task>'); KeyError if it is not one."""
    from dm_control import suite

    domain, task = suite_names()[name]
    env = suite.load(domain, task, task_kwargs={"random": 0})
    try:
        model = env.physics.model.ptr
        lookat, source = choose_lookat(model)
        timestep = float(env.control_timestep())
        return SuiteFacts(domain=domain, task=task, motor_dim=int(env.action_spec().shape[0]),
                          control_timestep=timestep, control_steps=int(round(env._step_limit)),  # noqa: SLF001
                          lookat=lookat, lookat_source=source, cameras=int(model.ncam))
    finally:
        env.close()
