"""MOSER's configuration (paper §4, appendix Table 3) as a frozen dataclass with named presets.

`paper` is Table 3 exactly (with the release's defaults where Table 3 is silent), `small` shows
learning on a 2-core CPU in under an hour, `smoke` runs end to end in under a minute.
Any field can be overridden with a dotted `key=value` string (`model.deter=128`), and a run
directory stores the resolved config first, so a resumed run can refuse a changed one.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field, fields, replace
from typing import Any


@dataclass(frozen=True)
class ModelConfig:
    """View-conditional world model (VWM, §4.1, Eq. 1)."""

    cnn_depth: int = 32
    """Encoder channels are depth x (1, 2, 4, 8); the decoder mirrors them (release models.py)."""
    embed: int = 1024
    """Encoder output size; 1024 is what the 4-conv stack yields at depth 32 on 64x64 input."""
    deter: int = 200
    """GRU (deterministic) state size."""
    hidden: int = 200
    """Hidden layer size inside the RSSM."""
    stoch: int = 30
    """Number of categorical latent variables."""
    classes: int = 32
    """Classes per categorical variable."""
    reward_units: int = 400
    """Width of the reward head's two hidden layers."""
    condition: str = "action"
    """What the image decoder sees besides the latent: 'action' (the sensory action a^s, Eq. 1),
    'pose' (the normalised camera state c) or 'none' (the 'w/o VWM' ablation)."""
    kl_balance: float = 0.8
    """Share of the KL gradient that trains the prior (DreamerV2 KL balancing)."""
    kl_scale: float = 1.0
    """beta in Eq. 1."""
    free_nats: float = 0.0
    """KL free bits, applied after averaging; 0 as in the release's balanced branch."""
    lr: float = 6e-4
    """World-model Adam learning rate (Table 3)."""
    grad_clip: float = 100.0
    """Global gradient-norm clip (Table 3)."""


@dataclass(frozen=True)
class IntrinsicConfig:
    """The sensory policy's intrinsic rewards (§4.2, Eq. 4-6). A weight of 0 removes a term."""

    amim: float = 0.1
    """alpha_1: weight of AMIM, the active mutual-information reward (Eq. 4)."""
    nfp: float = 1e-4
    """alpha_2: weight of NFP, the next-frame log-likelihood under the decoder (Eq. 5)."""
    frm: float = 1.0
    """alpha_3: weight of FRM, the reward head's prediction (Eq. 6)."""
    amim_form: str = "posterior_entropy"
    """'posterior_entropy': r^a = -H(posterior) (paper Eq. 4); 'info_gain': H(prior) - H(posterior)
    (the release, MOSER.py)."""
    source: str = "intrinsic"
    """'intrinsic' (MOSER) or 'env' (the environment reward: the MB-free baseline)."""


@dataclass(frozen=True)
class SacConfig:
    """Soft actor-critic (moser/sac.py): the sensory policy, DrQ's motor SAC, MF-joint, SUGARL and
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
class SensoryConfig(SacConfig):
    """The sensory SAC policy on the normalised camera state (§4.2, Algorithm 2)."""

    hidden: int = 256
    """Width of the two hidden layers of actor and critics."""
    batch: int = 500
    """SAC batch size (Table 3)."""
    init_alpha: float = 0.1
    """Initial entropy temperature (appendix Fig. 4 starts at 0.1)."""
    target_entropy: float | None = -3.0
    terminal_on_reset: bool = False
    """Whether a camera reset (leaving the box with out_of_bounds='reset') ends the sensory
    episode without bootstrapping, as in the release. Off by default: the paper's AMIM (-H) and
    NFP (a log-density with its constant) make r^s negative almost everywhere, so a terminal
    becomes a reward the policy seeks (measured: half of all reacher blocks ended out of bounds)."""
    updates_per_block: int = 1
    """SAC updates after each sensory transition (release `--sensor-policy-update-num 1`)."""
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    """The release uses [-2, 5] (reversed); we keep the usual SAC bounds."""
    reward_baseline: float = 0.0
    """Rate of a running mean subtracted from r^s before the transition is stored (0: off, as
    in the release). r^s rises as the world model trains (walker: AMIM from -44 to -18 nats in
    20k steps), so without it 90-96% of the replay's reward variance says when a block was
    collected, not where the camera was (docs/viewpoints.md). 0.02 averages over about one
    walker episode (50 blocks)."""


@dataclass(frozen=True)
class MotorConfig:
    """Dreamer actor-critic trained in imagination (§4.3)."""

    units: int = 400
    actor_layers: int = 4
    critic_layers: int = 3
    horizon: int = 15
    gamma: float = 0.99
    lam: float = 0.95
    actor_lr: float = 8e-5
    critic_lr: float = 8e-5
    grad_clip: float = 100.0
    explore_noise: float = 0.3
    """Gaussian noise added to the sampled motor action while collecting (release)."""
    init_std: float = 5.0
    min_std: float = 1e-4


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
    """Arithmetic of the training updates (moser/precision.py): 'fp32'; 'bf16' (autocast: matrix
    products and convolutions in bf16, fp32 master weights, losses, distributions and returns in
    fp32); 'auto' = bf16 where the device computes it natively (CUDA of compute capability >= 8,
    or a CPU with amx_bf16 or avx512_bf16), fp32 elsewhere. The Dreamer-family updates (MOSER,
    DreamerV2, MB-*) honour it; acting and intrinsic rewards run in fp32. Not in Table 3; the
    release runs fp32, DreamerV2's official code mixed precision."""
    log_every_episodes: int = 1
    camera: CameraConfig = field(default_factory=CameraConfig)

    def env_options(self, variant: str) -> dict[str, Any]:
        """Extra make_env arguments a method's config gives its env variant (SUGARL: the fovea)."""
        return {}


@dataclass(frozen=True)
class DreamerConfig(RunConfig):
    """A DreamerV2-style agent: world model + motor actor-critic (MOSER and the MB baselines)."""

    batch: int = 50
    """World-model and motor batch: sequences per update."""
    seq_len: int = 50
    """Sequence length T."""
    model: ModelConfig = field(default_factory=lambda: ModelConfig(condition="none"))
    """A fixed-view Dreamer has no sensory action: its decoder sees the latent only."""
    motor: MotorConfig = field(default_factory=MotorConfig)


@dataclass(frozen=True)
class MoserConfig(DreamerConfig):
    """One MOSER run: the Dreamer parts plus the sensory policy and its intrinsic rewards."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """The view-conditional world model (decoder condition a^s by default)."""
    intrinsic: IntrinsicConfig = field(default_factory=IntrinsicConfig)
    sensory: SensoryConfig = field(default_factory=SensoryConfig)


# Fields a resumed run may change without being refused: they extend or describe a run but do
# not change what has been computed so far.
RESUMABLE_CHANGES = frozenset({"total_env_steps", "device", "threads", "save_video", "precision"})

PRECISIONS = ("auto", "fp32", "bf16")
"""Valid values of RunConfig.precision (and of MINE's precision)."""

# Options added after runs already existed, with the value that computes what those runs did: a
# saved config without the key resumes when the new config has exactly this value.
ADDED_OPTIONS: dict[str, Any] = {"camera.d_min": None, "sensory.reward_baseline": 0.0, "sensor_phase": False}

_SMALL_MODEL = dict(cnn_depth=8, embed=256, deter=128, hidden=128, stoch=16, classes=16, reward_units=128)

PRESETS: dict[str, dict[str, Any]] = {
    # Appendix Table 3; DMC budget 1M env steps (release README).
    "paper": {},
    # Learns on one CPU core in about 1.5 hours: decoder depth 8 keeps a 16 x 32 update near
    # 0.55 s in bf16; 20 updates per 100 agent steps replay about 100 steps per agent step
    # (DreamerV2 replays 160; the 8 x 32 batches used before replayed 51 and learned too slowly).
    "small": {
        "total_env_steps": 100_000,
        "seed_env_steps": 5000,
        "batch": 16,
        "seq_len": 32,
        "train_every": 100,
        "updates_per_train": 20,
        "eval_every_env_steps": 10_000,
        "eval_episodes": 5,
        "render_quality": "fast",
        "checkpoint_every_env_steps": 10_000,
        "threads": 1,
        "model": _SMALL_MODEL,
        "motor": dict(units=128, actor_layers=3, critic_layers=3),
        "sensory": dict(batch=64, hidden=128),
    },
    # End to end in under a minute: every part runs, nothing is expected to learn.
    "smoke": {
        "total_env_steps": 1200,
        "seed_env_steps": 400,
        "batch": 4,
        "seq_len": 8,
        "train_every": 50,
        "updates_per_train": 2,
        "eval_every_env_steps": 600,
        "eval_episodes": 1,
        "render_quality": "fast",
        "checkpoint_every_env_steps": 400,
        "threads": 1,
        "model": dict(cnn_depth=8, embed=128, deter=32, hidden=32, stoch=4, classes=4, reward_units=32),
        "motor": dict(units=32, actor_layers=2, critic_layers=2, horizon=5),
        "sensory": dict(batch=8, hidden=32),
    },
}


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
    return replace(cfg, **changes)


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
    nested: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value (e.g. model.deter=128)")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r} conflicts with an earlier one")
        node[parts[-1]] = value
    return nested


def build_config(cls: type, presets: dict[str, dict[str, Any]], preset: str = "paper",
                 overrides: list[str] | dict[str, Any] | None = None, **top: Any) -> Any:
    """A validated config of dataclass `cls` from a preset name, dotted overrides and keyword fields.

    Every method's config is built here: MOSER's (make_config) and the baselines'.
    """
    if preset not in presets:
        raise ConfigError(f"unknown preset {preset!r}; valid: {', '.join(presets)}")
    cfg = _merge(cls(), presets[preset])
    if overrides:
        cfg = _merge(cfg, parse_overrides(overrides) if isinstance(overrides, list) else overrides)
    if top:
        cfg = _merge(cfg, top)
    cfg = resolve_camera(cfg)
    validate(cfg)
    return cfg


def make_config(preset: str = "paper", overrides: list[str] | dict[str, Any] | None = None, **top: Any) -> MoserConfig:
    """Build a validated MOSER config from a preset name, dotted overrides and keyword fields."""
    return build_config(MoserConfig, PRESETS, preset, overrides, **top)


def resolve_camera(cfg: Any) -> Any:
    """Fill camera.pose from camera.from_run: the final evaluation camera of a finished run."""
    cam = cfg.camera
    if cam.from_run is None:
        return cfg
    import csv
    from pathlib import Path

    run = Path(cam.from_run)
    if not (run / "DONE").exists() or not (run / "eval.csv").exists():
        raise ConfigError(f"camera.from_run={cam.from_run!r} is not a finished run (no DONE and eval.csv there)")
    with open(run / "eval.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    try:
        pose = tuple(float(rows[-1][f"final_camera_{axis}"]) for axis in ("d", "az", "el"))
    except (IndexError, KeyError, ValueError):
        raise ConfigError(f"{run / 'eval.csv'} has no final_camera_d/az/el in its last row") from None
    if cam.pose is not None and tuple(cam.pose) != pose:
        raise ConfigError(f"camera.pose={cam.pose} contradicts camera.from_run (its final camera is {pose})")
    return replace(cfg, camera=replace(cam, pose=pose))


def validate(cfg: RunConfig) -> None:
    """Raise ConfigError for values that cannot work (for any method's config)."""
    from moser.envs.camera import OUT_OF_BOUNDS_MODES, RENDER_QUALITIES

    choices = {
        ("model", "condition"): ("action", "pose", "none"),
        ("intrinsic", "amim_form"): ("posterior_entropy", "info_gain"),
        ("intrinsic", "source"): ("intrinsic", "env"),
        ("", "out_of_bounds"): OUT_OF_BOUNDS_MODES,
        ("", "render_quality"): RENDER_QUALITIES,
        ("", "device"): ("auto", "cpu", "cuda"),
        ("", "precision"): PRECISIONS,
    }
    for (group, name), valid in choices.items():
        if group and not hasattr(cfg, group):
            continue
        value = getattr(getattr(cfg, group) if group else cfg, name)
        if value not in valid:
            key = f"{group}.{name}" if group else name
            raise ConfigError(f"{key}={value!r} is not one of {', '.join(valid)}")
    positive = {"total_env_steps": cfg.total_env_steps, "train_every": cfg.train_every,
                "eval_every_env_steps": cfg.eval_every_env_steps, "eval_episodes": cfg.eval_episodes,
                "replay_capacity": cfg.replay_capacity, "checkpoint_every_env_steps": cfg.checkpoint_every_env_steps}
    for dotted in ("batch", "sensory.batch", "motor.horizon", "model.deter", "model.stoch", "model.classes"):
        node = cfg
        for part in dotted.split("."):
            node = getattr(node, part, None)
        if node is not None:
            positive[dotted] = node
    for key, value in positive.items():
        if value < 1:
            raise ConfigError(f"{key} must be >= 1, got {value}")
    if getattr(cfg, "seq_len", 2) < 2:
        raise ConfigError(f"seq_len must be >= 2, got {cfg.seq_len}")
    if cfg.sensor_every is not None and cfg.sensor_every < 1:
        raise ConfigError(f"sensor_every (k) must be >= 1, got {cfg.sensor_every}")
    if cfg.seed_env_steps < 0 or cfg.updates_per_train < 0:
        raise ConfigError("seed_env_steps and updates_per_train must be >= 0")
    if hasattr(cfg, "model") and not hasattr(cfg, "sensory") and cfg.model.condition != "none":
        raise ConfigError(f"model.condition={cfg.model.condition!r} needs a sensory policy; a fixed-view Dreamer takes none")
    if hasattr(cfg, "sensory") and not 0 <= cfg.sensory.reward_baseline <= 1:
        raise ConfigError(f"sensory.reward_baseline is a running-mean rate in [0, 1] (0: off); got {cfg.sensory.reward_baseline}")
    if hasattr(cfg, "intrinsic"):
        for name in ("amim", "nfp", "frm"):
            if getattr(cfg.intrinsic, name) < 0:
                raise ConfigError(f"intrinsic.{name} must be >= 0 (0 removes the term)")
    _validate_camera(cfg)
    method_check = getattr(cfg, "check", None)
    if callable(method_check):  # a method's own checks (e.g. SUGARL's fovea)
        try:
            method_check()
        except ValueError as err:
            raise ConfigError(str(err)) from None


def _validate_camera(cfg: RunConfig) -> None:
    from moser.envs.tasks import UnknownTaskError, check_pose, check_scale, floor_bounds, get_task  # no dm_control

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


def to_dict(cfg: RunConfig) -> dict[str, Any]:
    """Plain nested dict of a config (JSON-ready)."""
    return dataclasses.asdict(cfg)


def from_dict(data: dict[str, Any], cls: type = MoserConfig) -> Any:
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
