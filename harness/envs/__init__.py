"""Camera-controllable environments (gymnasium API) for MOSER and its baselines.

    from harness.envs import make_env, TASKS, get_task
    env = make_env("walker_walk", "active", seed=0)
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Importing this package imports neither dm_control nor mujoco (make_env does), sets
MUJOCO_GL=egl unless the user already chose a backend, and registers the gymnasium ids
`moser/<Task>-<variant>-v0` (harness/envs/registration.py). Conventions: docs/envs.md.
"""
from __future__ import annotations

import functools
import os

# Must happen before anything imports mujoco; a value the user set wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from harness.envs.tasks import TASKS, TaskSpec, UnknownTaskError, format_task_table, get_task  # noqa: E402

from harness.envs.tasks import suite_task  # noqa: E402

__all__ = ["make_env", "mjcf_cameras", "TASKS", "TaskSpec", "UnknownTaskError", "get_task", "suite_task", "format_task_table",
           "env_id", "register_envs", "DictActions"]


def mjcf_cameras(task) -> tuple[str, ...]:
    """The names of the MJCF cameras of `task`'s model, in id order (loads the model: dm_control).
    Config checks use it so that a camera id or name that does not exist fails before a run starts."""
    return _mjcf_cameras(get_task(task))


@functools.lru_cache(maxsize=None)
def _mjcf_cameras(spec: TaskSpec) -> tuple[str, ...]:  # a TaskSpec is frozen, so it is its own cache key
    if spec.suite == "dmc":
        from harness.envs.dmc import load_dmc as load
    else:
        from harness.envs.jaco import load_jaco as load
    env = load(spec, 0)  # held while its model is read: the physics is a weak reference to it (Jaco)
    model = env.physics.model
    names = tuple(model.id2name(i, "camera") or "" for i in range(model.ncam))
    del env
    return names


def make_env(task: str, variant: str = "active", seed: int = 0, *,
             render_quality: str = "paper",
             image_size: int = 64,
             sensor_every: int | None = None,
             sensor_scale=None,
             out_of_bounds: str = "reset",
             camera: int | str | None = None,
             camera_pose: tuple[float, float, float] | None = None,
             bounds=None,
             d_min: float | None = None,
             fovea=None,
             action_format: str = "flat"):
    """Build a camera env.

    task: a registry name (see TASKS / `reproduce list`) or a TaskSpec.
    variant: "active" (motor + 3-d sensory action), "fixed" (one view: camera_pose=(d, az, el),
        camera=MJCF id/name, or the task's fixed_camera), "multiview" (the task's two views
        stacked on the channel axis: pixels (6, H, W)), "fovea" (SUGARL's setting: a 2-d sensory
        action moves a masked crop over the fixed view; harness/envs/fovea.py).
    render_quality: "paper" (default scene), "paper-1k" (the same with a 1024^2 shadow map) or
        "fast" (shadows and reflections off).
    sensor_every, sensor_scale, bounds: override the registry's k, scale and camera bounds; the
        scale is one number (all axes) or three (distance units, degrees, degrees).
    d_min: a distance floor for the active camera (below it the camera is out of bounds); it must
        be >= 0 and <= the start distance.
    out_of_bounds: "reset" (release behaviour: back to the start pose, and
        info["sensor_terminal"]) or "clip".
    camera_pose: for "active", overrides the start pose; for "fixed" and "fovea", the view's pose.
    fovea: the "fovea" variant's harness.envs.fovea.FoveaSettings (or a dict of its fields); default
        SUGARL's DMC settings. Its obs_size replaces image_size.
    action_format: "flat" (one Box: motor then sensory) or "dict" (active-gym's convention:
        {"motor_action": Box, "sensory_action": Box}, for the active and fovea variants;
        harness/envs/actions.py).
    Raises ValueError (UnknownTaskError for an unknown task) on bad arguments.
    """
    from harness.envs.camera import OUT_OF_BOUNDS_MODES, RENDER_QUALITIES

    spec = get_task(task)
    # Cheap checks first, so a typo fails before dm_control loads.
    from harness.envs.registration import check_variant

    check_variant(variant)
    if render_quality not in RENDER_QUALITIES:
        raise ValueError(f"render_quality must be one of {RENDER_QUALITIES}; got {render_quality!r}")
    if out_of_bounds not in OUT_OF_BOUNDS_MODES:
        raise ValueError(f"out_of_bounds must be one of {OUT_OF_BOUNDS_MODES}; got {out_of_bounds!r}")
    from harness.envs.actions import ACTION_FORMATS

    if action_format not in ACTION_FORMATS:
        raise ValueError(f"action_format must be one of {ACTION_FORMATS}; got {action_format!r}")
    if action_format == "dict" and variant not in ("active", "fovea"):
        raise ValueError(f"action_format='dict' applies to the active and fovea variants (they have a sensory "
                         f"action); got variant {variant!r}")
    if sensor_every is not None and (not isinstance(sensor_every, int) or isinstance(sensor_every, bool)
                                     or sensor_every < 1):
        raise ValueError(f"sensor_every (k) must be an int >= 1; got {sensor_every!r}")
    from harness.envs.camera_env import CameraEnv

    if variant == "fovea":
        from harness.envs.fovea import FoveaSettings, FovealEnv, check_fovea

        settings = check_fovea(FoveaSettings(**fovea) if isinstance(fovea, dict) else (fovea or FoveaSettings()))
        base = CameraEnv(spec, "fixed", seed, render_quality=render_quality, image_size=settings.obs_size,
                         camera=camera, camera_pose=camera_pose)
        env = FovealEnv(base, settings)
    elif fovea is not None:
        raise ValueError(f"fovea= applies to the 'fovea' variant; got variant {variant!r}")
    else:
        env = CameraEnv(spec, variant, seed, render_quality=render_quality, image_size=image_size,
                        sensor_every=sensor_every, sensor_scale=sensor_scale,
                        out_of_bounds=out_of_bounds, camera=camera, camera_pose=camera_pose, d_min=d_min,
                        bounds=bounds)
    if action_format == "dict":
        from harness.envs.actions import DictActions

        env = DictActions(env)
    return env


def __getattr__(name: str):
    # DictActions needs gymnasium's wrappers; imported on first use.
    if name == "DictActions":
        from harness.envs.actions import DictActions

        return DictActions
    raise AttributeError(f"module 'harness.envs' has no attribute {name!r}")


from harness.envs.registration import env_id, register_envs  # noqa: E402

register_envs()
