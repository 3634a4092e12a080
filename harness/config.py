"""Run configs of the shared harness: the run-level settings every method shares, strict
frozen dataclasses with named presets and dotted overrides, and their checks.

A method's config extends RunConfig (moser/config.py, baselines/drq.py, baselines/sugarl.py), adds
its own groups, and checks itself in `check()` (each class calls super().check()); `validate`
runs the run-level checks and then the method's. A run directory stores the resolved config
first, so a resumed run can refuse a changed one (harness/rundir.py RunDir.check_config).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import types
import typing
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

@dataclass(frozen=True)
class SacConfig:
    """Soft actor-critic (harness/sac.py): the sensory policy, DrQ's motor SAC, MF-joint, SUGARL and
    the Fig. 1 state teacher all use it."""

    hidden: int = 256
    """Width of the hidden layers of actor and critics."""
    layers: int = 2
    """Hidden layers of actor and critics."""
    batch: int = 256
    actor_lr: float = 1e-4
    critic_lr: float = 1e-4
    alpha_lr: float = 1e-4
    init_alpha: float = 0.1
    """Initial entropy temperature."""
    target_entropy: float | None = None
    """None: -|A| (the usual choice)."""
    tau: float = 0.005
    """Polyak rate of the target critics (and of the target encoder, when there is one)."""
    gamma: float = 0.99
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    actor_update_every: int = 1
    """Critic updates per actor and temperature update (DrQ: 2)."""
    target_update_every: int = 1
    """Critic updates per Polyak step (DrQ: 2)."""

@dataclass(frozen=True)
class CameraConfig:
    """The camera of a fixed-view run (the `fixed` env variant: DreamerV2, DrQ, Fig. 7).

    At most one of `mjcf`, `pose` and `from_run` is set; none means the task's default view
    (MJCF camera 0; quadruped 2).
    """

    mjcf: int | None = None
    """An MJCF camera id of the task's model (`reproduce views` shows them)."""
    pose: tuple[float, float, float] | None = None
    """A free camera (distance, azimuth, elevation in degrees) looking at the task's look-at point,
    inside the task's camera bounds; on the command line `camera.pose=3,90,-45`."""
    from_run: str | None = None
    """A finished MOSER run directory: its final evaluation camera becomes `pose` (Fig. 7)."""
    d_min: float | None = None
    """A distance floor for the moving camera (active variant): below it the camera is out of
    bounds (reset or clip). None keeps the task's bounds (d >= 0)."""

@dataclass(frozen=True)
class RunConfig:
    """What every method's run shares: task, seed, budget, schedule, evaluation, checkpoints,
    device and rendering. The trainer reads only these; a method's config extends it."""

    task: str = "walker_walk"
    """Task registry name (`reproduce list`)."""
    seed: int = 0
    total_env_steps: int = 1_000_000
    """Environment (control) steps; one agent step is action_repeat of them."""
    seed_env_steps: int = 5000
    """Uniform-random motor actions with the camera at the start pose before training (release)."""
    train_every: int = 500
    """Agent steps between training phases (release: one 1000-env-step episode)."""
    updates_per_train: int = 100
    """Gradient updates per training phase."""
    eval_every_env_steps: int = 10_000
    eval_episodes: int = 10
    replay_capacity: int = 1_000_000
    """Agent steps kept in the replay (capped at what the run adds)."""
    sensor_every: int | None = None
    """k: agent steps between sensory actions; None takes the task's registry value."""
    sensor_scale: float | tuple[float, float, float] | None = None
    """Sensory action scale: one number for all axes (the release) or three (distance units,
    degrees, degrees), e.g. sensor_scale=0.1,1,1; None takes the task's registry value."""
    out_of_bounds: str = "reset"
    """Camera leaving the box: 'reset' (the release: back to the start pose, sensory episode ends)
    or 'clip'."""
    render_quality: str = "paper"
    """'paper' (default scene, the release's frames), 'paper-1k' (the same with a 1024^2 shadow
    map: near-identical 64x64 frames, faster on a software GL) or 'fast' (no shadows or reflections)."""
    checkpoint_every_env_steps: int = 50_000
    """Checkpoints are also written after every evaluation and at the end."""
    save_video: bool = False
    """Write a GIF of the first evaluation episode: the agent's view beside a fixed third-person view."""
    device: str = "auto"
    """'auto' (CUDA when available), 'cpu' or 'cuda'."""
    threads: int = 0
    """torch CPU threads; 0 leaves torch's default. Batch-1 acting with small nets runs much
    faster on one thread when the cores are shared (measured: 10x in smoke runs)."""
    precision: str = "auto"
    """Arithmetic of the training updates (harness/precision.py): 'fp32'; 'bf16' (autocast: matrix
    products and convolutions in bf16, fp32 master weights, losses, distributions and returns in
    fp32); 'auto' = bf16 where the device computes it natively (CUDA of compute capability >= 8,
    or a CPU with amx_bf16 or avx512_bf16), fp32 elsewhere. The Dreamer-family updates (MOSER,
    DreamerV2, MB-*) honour it; acting and intrinsic rewards run in fp32. Not in Table 3; the
    release runs fp32, DreamerV2's official code mixed precision."""
    log_every_episodes: int = 1
    logger: str = "csv"
    """Where the train and eval rows go besides the CSVs (which are always written and are the
    source of truth): 'csv' (nowhere else) or 'tensorboard' (<run>/tensorboard/ event files: the
    scalars, the camera pose, and the videos when save_video=true; the `tensorboard` extra)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    eval_camera: str = "learned"
    """The camera of evaluation episodes: 'learned' (the sensory policy acts, deterministically: the
    paper's protocol, appendix Fig. 3) or 'start' (held at the start pose: what the release's
    evaluation measured, since its env.reset() puts the camera back every episode). Fixed-camera
    methods are the same under both. `reproduce rescore RUN` scores a checkpoint under either."""

    ADDED_OPTIONS: ClassVar[dict[str, Any]] = {"camera.d_min": None, "eval_camera": "learned"}
    """Options added after runs already existed, with the value that computes what those runs did:
    a saved config without the key resumes when the new config has exactly this value. A method's
    config adds its own (added_options() merges them over the class hierarchy)."""
    CHANGED_DEFAULTS: ClassVar[dict[str, Any]] = {}
    """Options whose default changed after runs already existed, with the old default: a saved run
    that holds the old value resumes under it when the new config keeps the new default (the run
    directory is resumed under its own config, harness/rundir.py RunDir.adopt_changed_defaults)."""

    def env_options(self, variant: str) -> dict[str, Any]:
        """Extra make_env arguments a method's config gives its env variant (SUGARL: the fovea)."""
        return {}

    def check(self) -> None:
        """Raise ConfigError (or ValueError) for values that cannot work. Each config class checks
        its own fields and chains super().check(); this root checks the run-level ones."""
        _check_run_fields(self)

    @classmethod
    def added_options(cls) -> dict[str, Any]:
        """ADDED_OPTIONS of this class and every base, the most derived winning."""
        return _merged_class_dict(cls, "ADDED_OPTIONS")

    @classmethod
    def changed_defaults(cls) -> dict[str, Any]:
        """CHANGED_DEFAULTS of this class and every base, the most derived winning."""
        return _merged_class_dict(cls, "CHANGED_DEFAULTS")


def _merged_class_dict(cls: type, name: str) -> dict[str, Any]:
    merged: dict[str, Any] = {}
    for klass in reversed(cls.__mro__):
        merged.update(vars(klass).get(name, {}))
    return merged

# Fields a resumed run may change without being refused: they extend or describe a run but do
# not change what has been computed so far.
RESUMABLE_CHANGES = frozenset({"total_env_steps", "device", "threads", "save_video", "precision", "logger"})

PRECISIONS = ("auto", "fp32", "bf16")
"""Valid values of RunConfig.precision (and of MINE's precision)."""
EVAL_CAMERAS = ("learned", "start")
"""Valid values of RunConfig.eval_camera: the evaluation protocols."""
class ConfigError(ValueError):
    """A malformed preset name, override or config value."""


def _merge(cfg: Any, updates: dict[str, Any], where: str = "") -> Any:
    """Return a copy of dataclass `cfg` with nested `updates` applied, refusing unknown keys."""
    known = {f.name: f for f in fields(cfg)}
    changes = {}
    for key, value in updates.items():
        if key not in known:
            raise ConfigError(f"unknown option {where + key!r}; valid: {', '.join(where + k for k in known)}")
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"option {where + key!r} is a group; set its fields, e.g. {where + key}.<field>=...")
            changes[key] = _merge(current, value, where + key + ".")
        else:
            changes[key] = _coerce(value, current, where + key)
            hint = _field_types(type(cfg)).get(key)
            if hint is not None and not _type_ok(changes[key], hint):
                raise ConfigError(f"option {where + key!r} takes {_describe(hint)}, got {value!r}")
    return replace(cfg, **changes)


@functools.lru_cache(maxsize=None)
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _type_ok(value: Any, hint: Any) -> bool:
    """Whether `value` fits a field annotation (unions, None, bool, int, float, str, tuple; others pass)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, arm) for arm in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if hint is tuple or origin is tuple:
        return isinstance(value, tuple)
    return True


def _describe(hint: Any) -> str:
    """A field annotation in words, for errors: 'an integer or none'."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(arm) for arm in typing.get_args(hint))
    words = {type(None): "none", bool: "true/false", int: "an integer", float: "a number", str: "a string"}
    if hint in words:
        return words[hint]
    return "numbers separated by commas" if hint is tuple or origin is tuple else str(hint)


def _coerce(value: Any, current: Any, name: str) -> Any:
    """Parse a CLI string into the type of the field's current value ('3,90,-45' -> a tuple)."""
    if not isinstance(value, str) or isinstance(current, str):
        return tuple(value) if isinstance(value, list) else value
    text = value.strip()
    if text.lower() in ("none", "null"):
        return None
    if "," in text:
        try:
            return tuple(float(x) for x in text.split(","))
        except ValueError:
            raise ConfigError(f"option {name!r} takes numbers separated by commas, got {value!r}") from None
    if isinstance(current, bool):
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"option {name!r} takes true/false, got {value!r}")
    try:
        number = float(text)
    except ValueError:
        if current is None:
            return text
        raise ConfigError(f"option {name!r} takes a number, got {value!r}") from None
    if isinstance(current, int) or (current is None and number.is_integer() and "." not in text and "e" not in text):
        if not number.is_integer():
            raise ConfigError(f"option {name!r} takes an integer, got {value!r}")
        return int(number)
    return number


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """Turn ['model.deter=128', 'seed=3'] into a nested dict."""
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value (e.g. model.deter=128)")
    return nest((key.strip(), value) for key, value in (item.split("=", 1) for item in items))


def nest(pairs) -> dict[str, Any]:
    """Turn (dotted key, value) pairs, e.g. ('model.deter', '128'), into the nested dict _merge takes."""
    nested: dict[str, Any] = {}
    for key, value in pairs:
        *parents, leaf = key.split(".")
        node = nested
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {key}={value} conflicts with an earlier one")
        node[leaf] = value
    return nested


def build_config(cls: type, presets: dict[str, dict[str, Any]], preset: str = "paper",
                 overrides: list[str] | dict[str, Any] | None = None, **top: Any) -> Any:
    """A validated config of dataclass `cls` from a preset name, dotted overrides and keyword fields.

    Every method's config is built here: MOSER's (make_config) and the baselines'. camera.from_run
    is left to harness.rundir.resolve_camera, which its callers apply: it reads a run directory.
    """
    if preset not in presets:
        raise ConfigError(f"unknown preset {preset!r}; valid: {', '.join(presets)}")
    cfg = _merge(cls(), presets[preset])
    if isinstance(overrides, tuple):
        overrides = list(overrides)
    elif overrides is not None and not isinstance(overrides, (list, dict)):
        got = f"str {overrides!r}: write [{overrides!r}]" if isinstance(overrides, str) else type(overrides).__name__
        raise ConfigError(f"overrides must be a list of 'key=value' strings (or a nested dict); got {got}")
    if overrides:
        cfg = _merge(cfg, parse_overrides(overrides) if isinstance(overrides, list) else overrides)
    if top:
        cfg = _merge(cfg, top)
    validate(cfg)
    return cfg


def with_overrides(cfg: Any, overrides: list[str]) -> Any:
    """`cfg` with dotted `overrides` applied (as build_config applies them), validated."""
    cfg = _merge(cfg, parse_overrides(overrides))
    validate(cfg)
    return cfg


def validate(cfg: RunConfig) -> None:
    """Raise ConfigError for values that cannot work: `cfg.check()`, which each config class
    chains with super().check() down to RunConfig's run-level checks."""
    try:
        cfg.check()
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError(str(err)) from None


def _check_run_fields(cfg: RunConfig) -> None:
    """The run-level checks every method shares (RunConfig.check)."""
    from harness.envs.camera import OUT_OF_BOUNDS_MODES, RENDER_QUALITIES

    choices = {"out_of_bounds": OUT_OF_BOUNDS_MODES, "render_quality": RENDER_QUALITIES,
               "device": ("auto", "cpu", "cuda"), "precision": PRECISIONS, "eval_camera": EVAL_CAMERAS}
    for name, valid in choices.items():
        if getattr(cfg, name) not in valid:
            raise ConfigError(f"{name}={getattr(cfg, name)!r} is not one of {', '.join(valid)}")
    positive = {"total_env_steps": cfg.total_env_steps, "train_every": cfg.train_every,
                "eval_every_env_steps": cfg.eval_every_env_steps, "eval_episodes": cfg.eval_episodes,
                "replay_capacity": cfg.replay_capacity, "checkpoint_every_env_steps": cfg.checkpoint_every_env_steps}
    for key, value in positive.items():
        if value < 1:
            raise ConfigError(f"{key} must be >= 1, got {value}")
    if cfg.sensor_every is not None and cfg.sensor_every < 1:
        raise ConfigError(f"sensor_every (k) must be >= 1, got {cfg.sensor_every}")
    if cfg.seed_env_steps < 0 or cfg.updates_per_train < 0:
        raise ConfigError("seed_env_steps and updates_per_train must be >= 0")
    if cfg.device == "cuda":  # torch is imported only here: listing and dry runs ask for no device
        import torch

        if not torch.cuda.is_available():
            raise ConfigError("device=cuda was asked for but this machine has no CUDA device (or torch is a CPU "
                              "build); use device=auto or device=cpu")
    for name in ("seed", "threads"):  # threads 0: torch's default
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ConfigError(f"{name} must be an integer >= 0, got {value!r}")
    if cfg.replay_capacity > MAX_REPLAY_CAPACITY:
        raise ConfigError(f"replay_capacity={cfg.replay_capacity} is above {MAX_REPLAY_CAPACITY:,} agent steps "
                          "(the paper's 1M plus room); the projected memory is in `reproduce <experiment> --dry-run`")
    check_numbers(cfg)
    _validate_camera(cfg)
    from harness.loggers import check_logger  # numpy only; tensorboard is looked for, not imported

    check_logger(cfg.logger)


MAX_REPLAY_CAPACITY = 10_000_000
"""Agent steps a replay may hold: 10x the paper's 1M (a 64x64 frame is 12 KB, so 120 GB uncompressed)."""


def check_numbers(cfg: Any, prefix: str = "") -> None:
    """ConfigError naming the option for numbers that cannot work, in every group of `cfg`: a float
    that is not finite, a learning rate (a field ending in `lr`) below 0, a discount
    (`gamma`, `discount`) outside (0, 1], a Polyak rate (`tau`) outside (0, 1]."""
    for f in dataclasses.fields(cfg):
        value, name = getattr(cfg, f.name), prefix + f.name
        if dataclasses.is_dataclass(value):
            check_numbers(value, name + ".")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be a finite number, got {value}")
        if f.name.endswith("lr") and value < 0:  # 0 freezes a part, which tests and probes use
            raise ConfigError(f"{name} is a learning rate and must be >= 0, got {value}")
        if f.name in ("gamma", "discount", "tau") and not 0 < value <= 1:
            raise ConfigError(f"{name} must be in (0, 1], got {value}")


def check_positive(cfg: Any, dotted: tuple[str, ...]) -> None:
    """ConfigError naming the first of the dotted fields of `cfg` below 1."""
    for name in dotted:
        node = cfg
        for part in name.split("."):
            node = getattr(node, part)
        if node < 1:
            raise ConfigError(f"{name} must be >= 1, got {node}")


def _validate_camera(cfg: RunConfig) -> None:
    from harness.envs.tasks import UnknownTaskError, check_pose, check_scale, floor_bounds, get_task  # no dm_control

    cam = cfg.camera
    try:
        task = get_task(cfg.task)
    except UnknownTaskError:
        task = None  # the unknown task is reported by the caller, with the list of known ones
    try:
        if cfg.sensor_scale is not None:
            check_scale(cfg.sensor_scale)
        if cam.d_min is not None and task is not None:
            floor_bounds(task.bounds, cam.d_min, cam.pose or task.start_pose)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    if cam.mjcf is not None and cam.pose is not None:
        raise ConfigError("give camera.mjcf (an MJCF camera id) or camera.pose / camera.from_run, not both")
    if cam.mjcf is not None and (not isinstance(cam.mjcf, int) or isinstance(cam.mjcf, bool) or cam.mjcf < 0):
        raise ConfigError(f"camera.mjcf must be an MJCF camera id >= 0, got {cam.mjcf!r}")
    if cam.pose is not None and task is not None:
        try:
            check_pose(cam.pose, task.bounds, "camera.pose")
        except ValueError as err:
            raise ConfigError(str(err)) from None


def check_env_variant(cfg: RunConfig, variant: str) -> None:
    """ConfigError for camera options the env variant a method trains on cannot honour: a moving
    camera (active) takes a start pose, not an MJCF view; fixed views take no distance floor; the
    multiview variant's views are the task's. MJCF camera ids and names are checked against the
    task's model (this loads it), so a run never fails at start on a camera that does not exist."""
    cam = cfg.camera
    if variant == "active" and cam.mjcf is not None:
        raise ConfigError("camera.mjcf picks a fixed view; this method moves the camera (its start pose is "
                          "camera.pose=d,az,el)")
    if variant in ("fixed", "fovea") and cam.d_min is not None:
        raise ConfigError("camera.d_min is a floor for the moving camera; a fixed view has none")
    if variant == "multiview" and (cam.mjcf is not None or cam.pose is not None or cam.d_min is not None):
        raise ConfigError(f"camera.mjcf / camera.pose / camera.d_min do not apply to the {variant!r} variant (its "
                          "views are the task's)")
    if cam.mjcf is not None and variant in ("fixed", "fovea"):
        from harness.envs import mjcf_cameras
        from harness.envs.tasks import UnknownTaskError, format_cameras

        try:
            names = mjcf_cameras(cfg.task)
        except UnknownTaskError:
            return  # reported by the caller, with the list of known tasks
        if not 0 <= cam.mjcf < len(names):
            raise ConfigError(f"camera.mjcf={cam.mjcf}: {cfg.task} has no such MJCF camera; its cameras: "
                              f"{format_cameras(names)}")


def resolved_dict(cfg: RunConfig) -> dict[str, Any]:
    """to_dict with the task's registry values filled in where the config leaves them to the task
    (sensor_every, sensor_scale): two configs with equal resolved dicts train the same run."""
    from harness.envs.tasks import get_task

    out = to_dict(cfg)
    task = get_task(cfg.task)
    if out.get("sensor_every") is None:
        out["sensor_every"] = task.sensor_every
    if out.get("sensor_scale") is None:
        out["sensor_scale"] = task.sensor_scale
    return out


def trained_dict(cfg: RunConfig) -> dict[str, Any]:
    """resolved_dict with `precision` as this machine computes it for the run's device where that is
    known without torch (auto: bf16 or fp32, harness/machine.py): equal trained dicts of two runs on
    this machine train the same run (precision=fp32 beside auto on a CPU without bf16)."""
    from harness.machine import planned_precision

    out = resolved_dict(cfg)
    out["precision"] = planned_precision(cfg.precision, cfg.device) or cfg.precision
    return out


def to_dict(cfg: RunConfig) -> dict[str, Any]:
    """Plain nested dict of a config (JSON-ready)."""
    return dataclasses.asdict(cfg)


def from_dict(data: dict[str, Any], cls: type) -> Any:
    """Inverse of to_dict; refuses unknown keys."""
    cfg = _merge(cls(), data)
    validate(cfg)
    return cfg


def config_diff(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two nested config dicts."""
    keys = sorted(set(old) | set(new))
    diffs = []
    for key in keys:
        a, b = old.get(key, "<missing>"), new.get(key, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            diffs += config_diff(a, b, prefix + key + ".")
        elif json.dumps(a) != json.dumps(b):
            diffs.append(prefix + key)
    return diffs