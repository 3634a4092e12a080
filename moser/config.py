"""MOSER's configuration (paper §4, appendix Table 3) as frozen dataclasses with named presets.

`paper` is Table 3 exactly (with the release's defaults where Table 3 is silent), `small` shows
learning on a 2-core CPU in under an hour, `smoke` runs end to end in under a minute.
Any field can be overridden with a dotted `key=value` string (`model.deter=128`); the run-level
part (RunConfig), the override machinery and the checks are the harness's (harness/config.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from harness.config import ConfigError, RunConfig, SacConfig, build_config, check_positive
from harness.rundir import resolve_camera

CONDITIONS = ("action", "pose", "none")
"""What the image decoder may see besides the latent (ModelConfig.condition)."""
AMIM_FORMS = ("posterior_entropy", "info_gain")
REWARD_SOURCES = ("intrinsic", "env")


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
    amim_form: str = "info_gain"
    """'info_gain': H(prior) - H(posterior), the release's (MOSER.py:506-511, logged
    `train/sensor_mi_gain`), which the appendix's Fig. 5 plots rising from 0 to about 20 nats: what
    produced the published numbers. 'posterior_entropy': -H(posterior), Eq. 4 as printed (never
    positive; the `paper-literal` variant)."""
    source: str = "intrinsic"
    """'intrinsic' (MOSER) or 'env' (the environment reward: the MB-free baseline)."""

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
    terminal_on_reset: bool = True
    """Whether a camera reset (leaving the box with out_of_bounds='reset') ends the sensory
    episode without bootstrapping: the release's `sensor_done` (env_wrapper.py:494-504), so "dive,
    get reset, dive again" forfeits the value of what follows. Off in `paper-literal`: with Eq. 4's
    -H(posterior) r^s is negative almost everywhere, and a terminal becomes a prize (measured:
    half of all reacher blocks ended out of bounds)."""
    updates_per_block: int = 1
    """SAC updates after each sensory transition (release `--sensor-policy-update-num 1`)."""
    log_std_min: float = -2.0
    log_std_max: float = 5.0
    """The release's bounds (models.py, DiagGaussianActor): the initial std is about e^1.5 = 4.5, so
    early sensory actions saturate near +-1 and the camera random-walks before the policy commits.
    `paper-literal` keeps the usual SAC bounds [-5, 2] (initial std about 0.22: the camera follows
    the actor's random initial mean)."""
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
class DreamerConfig(RunConfig):
    """A DreamerV2-style agent: world model + motor actor-critic (MOSER and the MB baselines)."""

    batch: int = 50
    """World-model and motor batch: sequences per update."""
    seq_len: int = 50
    """Sequence length T."""
    model: ModelConfig = field(default_factory=lambda: ModelConfig(condition="none"))
    """A fixed-view Dreamer has no sensory action: its decoder sees the latent only."""
    motor: MotorConfig = field(default_factory=MotorConfig)

    HAS_SENSORY_POLICY: ClassVar[bool] = False
    """Whether the config carries a sensory policy whose action the decoder may be conditioned on."""

    def check(self) -> None:
        """World model and motor checks; a fixed-view Dreamer's decoder sees no view condition."""
        if self.model.condition not in CONDITIONS:
            raise ConfigError(f"model.condition={self.model.condition!r} is not one of {', '.join(CONDITIONS)}")
        check_positive(self, ("batch", "motor.horizon", "model.deter", "model.stoch", "model.classes"))
        if self.seq_len < 2:
            raise ConfigError(f"seq_len must be >= 2, got {self.seq_len}")
        if not self.HAS_SENSORY_POLICY and self.model.condition != "none":
            raise ConfigError(f"model.condition={self.model.condition!r} needs a sensory policy; a fixed-view Dreamer takes none")
        super().check()

@dataclass(frozen=True)
class MoserConfig(DreamerConfig):
    """One MOSER run: the Dreamer parts plus the sensory policy and its intrinsic rewards."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """The view-conditional world model (decoder condition a^s by default)."""
    intrinsic: IntrinsicConfig = field(default_factory=IntrinsicConfig)
    sensory: SensoryConfig = field(default_factory=SensoryConfig)

    ADDED_OPTIONS: ClassVar[dict[str, Any]] = {"sensory.reward_baseline": 0.0}
    HAS_SENSORY_POLICY: ClassVar[bool] = True
    CHANGED_DEFAULTS: ClassVar[dict[str, Any]] = {
        "intrinsic.amim_form": "posterior_entropy", "sensory.log_std_min": -5.0, "sensory.log_std_max": 2.0,
        "sensory.terminal_on_reset": False}
    """The defaults before learning math 3 (harness/rundir.py): a run saved with them resumes under them."""

    def check(self) -> None:
        """The sensory policy and the intrinsic rewards."""
        for name, valid in (("amim_form", AMIM_FORMS), ("source", REWARD_SOURCES)):
            if getattr(self.intrinsic, name) not in valid:
                raise ConfigError(f"intrinsic.{name}={getattr(self.intrinsic, name)!r} is not one of {', '.join(valid)}")
        check_positive(self, ("sensory.batch",))
        if not 0 <= self.sensory.reward_baseline <= 1:
            raise ConfigError(f"sensory.reward_baseline is a running-mean rate in [0, 1] (0: off); got {self.sensory.reward_baseline}")
        for name in ("amim", "nfp", "frm"):
            if getattr(self.intrinsic, name) < 0:
                raise ConfigError(f"intrinsic.{name} must be >= 0 (0 removes the term)")
        super().check()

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

PAPER_LITERAL: tuple[str, ...] = ("intrinsic.amim_form=posterior_entropy", "sensory.log_std_min=-5",
                                   "sensory.log_std_max=2", "sensory.terminal_on_reset=false")
"""The `paper-literal` variant: Eq. 4 as printed (-H(posterior)), with the choices that make it
trainable (the usual SAC log-std bounds; camera resets bootstrap). Learning math 2's default."""


def make_config(preset: str = "paper", overrides: list[str] | dict[str, Any] | None = None, **top: Any) -> MoserConfig:
    """Build a validated MOSER config from a preset name, dotted overrides and keyword fields
    (camera.from_run resolved: harness.rundir.resolve_camera)."""
    return resolve_camera(build_config(MoserConfig, PRESETS, preset, overrides, **top))


