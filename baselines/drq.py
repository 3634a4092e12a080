"""The DrQ family (Yarats et al. 2021; appendix D.2, Fig. 7): DrQ on a fixed camera, MF-multiview
(two fixed views stacked as 6 channels) and MF-joint (the actor outputs [a^m, a^s] from [z_t; c_t],
the critic is Q(z, c, a^m, a^s), and a^s moves the real camera every k steps).

    encoder   4 conv 3x3 (stride 2, 1, 1, 1) -> Linear(feature_dim) -> LayerNorm -> tanh, trained by the
              critic only; the actor sees its output detached (DrQ's tied convs, one module here)
    views     replicate pad `image_pad` then a random crop back to 64x64, independently per sample;
              the soft target averages K views of s', the critic loss sums over M views of s
    replay    the harness's SequenceReplay of single uint8 frames; a transition is a window of
              frame_stack + 1 rows (harness/replay.py sample_transitions), with frames before an
              episode start replaced by its first frame; its `condition` column holds each state's
              sensory phase (joint camera methods)
    init      every Linear orthogonal with zero bias (DrQ's utils.weight_init; its convolutions
              keep torch's default here)
The SAC itself is harness/sac.py, the loop is harness/trainer.py. Inputs are 64x64 (the paper's MF
baselines), not DrQ's 84x84. PixelAgent and PixelConfig hold what DrQ, DrQ-v2 (baselines/drqv2.py)
and SUGARL share. docs/baselines.md has the fidelity table.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from harness.config import RunConfig, SacConfig


@dataclass(frozen=True)
class PixelConfig(RunConfig):
    """What the pixel model-free agents share (DrQ, DrQ-v2, SUGARL): the conv stack, the frame stack,
    the random shift and, for the joint camera methods, the sensory phase."""

    encoder_depth: int = 32
    """Filters of each of the 4 convolutions."""
    frame_stack: int = 3
    """Consecutive frames stacked on the channel axis."""
    image_pad: int = 4
    """Replicate padding of the random shift (shifts of up to +-image_pad pixels)."""
    sensor_phase: bool = False
    """Joint camera methods (MF-joint, sugarl_camera): the critic and actor also see where the step
    falls in the sensory period, [a^s applies now, (t mod k) / k], because the env applies a^s only
    every k steps and the stored a^s of the other steps changed nothing (docs/baselines.md)."""

    ADDED_OPTIONS: ClassVar[dict[str, Any]] = {"sensor_phase": False}

    def sensory_dim(self) -> int:
        """Size of the sensory part of the action (0: motor actions only)."""
        return 0

    def sees_camera(self) -> bool:
        """Whether the features carry the camera state c (and the sensory phase)."""
        return False

    def check(self) -> None:
        """Pixel-agent checks (harness.config.validate calls this)."""
        if self.sensor_phase and not self.sees_camera():
            raise ValueError("sensor_phase=true needs a joint camera method (mf_joint, sugarl_camera)")
        super().check()


@dataclass(frozen=True)
class DrqConfig(PixelConfig):
    """A DrQ run: the run-level settings, the SAC, the pixel encoder and DrQ's augmentation."""

    sac: SacConfig = field(default_factory=lambda: SacConfig(
        hidden=1024, layers=2, batch=512, actor_lr=1e-3, critic_lr=1e-3, alpha_lr=1e-3, init_alpha=0.1,
        tau=0.01, log_std_min=-10.0, log_std_max=2.0, actor_update_every=2, target_update_every=2))
    """DrQ's SAC (baselines.md §2.1; the paper's batch 512)."""
    feature_dim: int = 50
    """Encoder output after Linear + LayerNorm + tanh."""
    k_target: int = 2
    """K: augmented views of s' whose soft targets are averaged."""
    m_critic: int = 2
    """M: augmented views of s whose critic losses are summed."""
    joint: bool = False
    """MF-joint: the actor also outputs the sensory action and sees the camera state c."""

    def sensory_dim(self) -> int:
        """Size of the sensory part of the action: the camera's 3 for joint methods, else 0."""
        return 3 if self.joint else 0

    def sees_camera(self) -> bool:
        """Whether the encoder's features carry the camera state c (and the sensory phase)."""
        return self.joint


# ----- network and augmentation ------------------------------------------------------------------
def random_shift(pixels, pad: int, generator=None):
    """DrQ's augmentation: replicate-pad by `pad`, then crop back at a random offset per sample.

    pixels (B, C, H, W), uint8 or float; each output is its input shifted by (dy, dx) in
    [-pad, pad]^2, with edge pixels repeated where the shift uncovers the border. Callers shift the
    uint8 frames and scale after: a gather commutes with the elementwise scaling, so the values are
    the same, with a quarter of the bytes moved.
    """
    import torch
    import torch.nn.functional as F

    if pad == 0:
        return pixels
    b, _, h, w = pixels.shape
    oy = torch.randint(0, 2 * pad + 1, (b,), generator=generator, device=pixels.device)
    ox = torch.randint(0, 2 * pad + 1, (b,), generator=generator, device=pixels.device)
    # replicate padding of uint8 is not implemented on every backend; float pads either way
    padded = F.pad(pixels if pixels.is_floating_point() or pixels.device.type == "cpu" else pixels.float(),
                   (pad, pad, pad, pad), mode="replicate")
    if pixels.device.type == "cpu":
        # one strided copy per sample: the generic advanced-index kernel moves one element at a
        # time and took most of a DrQ-v2 update's non-matmul time (results/bench/floor_small_drqv2_sugarl.json)
        out = torch.empty_like(pixels)
        for i, (y, x) in enumerate(zip(oy.tolist(), ox.tolist())):
            out[i] = padded[i, :, y:y + h, x:x + w]
        return out
    rows = (oy[:, None] + torch.arange(h, device=pixels.device))[:, :, None]  # (B, H, 1)
    cols = (ox[:, None] + torch.arange(w, device=pixels.device))[:, None, :]  # (B, 1, W)
    batch = torch.arange(b, device=pixels.device)[:, None, None]
    return padded.permute(0, 2, 3, 1)[batch, rows, cols].permute(0, 3, 1, 2).to(pixels.dtype)


def to_unit(pixels):
    """uint8 frames as float32 in [0, 1]: pixels / 255, divided in place (one allocation, same values)."""
    return pixels.float().div_(255.0)


def drq_weight_init(module, convs: bool = False) -> None:
    """Every Linear orthogonal with zero bias (denisyarats/drq and facebookresearch/drqv2
    utils.weight_init); with `convs`, every Conv2d orthogonal with ReLU gain and zero bias as well
    (both originals do; this harness's DrQ leaves its convolutions at torch's default)."""
    from torch import nn

    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight.data)
        elif convs and isinstance(m, nn.Conv2d):
            nn.init.orthogonal_(m.weight.data, nn.init.calculate_gain("relu"))
        else:
            continue
        if m.bias is not None:
            m.bias.data.fill_(0.0)


def make_convs(in_channels: int, depth: int, image_size: int):
    """The DrQ / DrQ-v2 conv stack: 4 convs 3x3 of `depth` filters (strides 2, 1, 1, 1), ReLU,
    flattened (32 x 35 x 35 at depth 32 on 84 px); returns (module, flat output size)."""
    import torch
    from torch import nn

    convs = nn.Sequential(
        nn.Conv2d(in_channels, depth, 3, stride=2), nn.ReLU(),
        nn.Conv2d(depth, depth, 3, stride=1), nn.ReLU(),
        nn.Conv2d(depth, depth, 3, stride=1), nn.ReLU(),
        nn.Conv2d(depth, depth, 3, stride=1), nn.ReLU(), nn.Flatten())
    with torch.no_grad():
        flat = convs(torch.zeros(1, in_channels, image_size, image_size)).shape[-1]
    return convs, flat


def make_encoder(in_channels: int, depth: int, feature_dim: int, image_size: int, with_camera: bool, extra: int = 3):
    """DrQ's pixel encoder, plus `extra` state numbers appended to its output when `with_camera`
    (the camera state of MF-joint and sugarl_camera, and their sensory phase)."""
    import torch
    from torch import nn

    class DrqEncoder(nn.Module):
        def __init__(self):
            super().__init__()
            self.convs, flat = make_convs(in_channels, depth, image_size)
            self.head = nn.Sequential(nn.Linear(flat, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
            self.out_dim = feature_dim + (extra if with_camera else 0)

        def forward(self, obs):
            pixels, camera = obs if with_camera else (obs, None)
            z = self.head(self.convs(pixels))
            return torch.cat([z, camera], -1) if with_camera else z

    return DrqEncoder()


# ----- the agent ---------------------------------------------------------------------------------------
class PixelAgent:
    """What the pixel model-free agents share behind the trainer's contract (harness/agent.py): the
    frame stack, uniform seeding actions, the replay and its n-step transitions, the sensory phase of
    the joint camera methods, and the averaging of update scalars. A subclass builds its learner and
    gives `policy_action`, `train_step`, `checkpoint` and `restore` (DrqAgent: SAC; baselines/drqv2.py:
    DDPG)."""

    metrics: tuple[str, ...] = ()
    """train.csv columns beyond the trainer's own: a subclass declares its learner's update scalars."""
    """train.csv columns this agent reports beyond the trainer's own (harness/trainer.py)."""

    def __init__(self, cfg: PixelConfig, motor_dim: int, pixel_shape: tuple[int, int, int], capacity: int,
                 device, rng: np.random.Generator):
        import torch

        from harness.envs import get_task
        from harness.replay import SequenceReplay

        self.cfg, self.motor_dim, self.device, self.rng = cfg, motor_dim, device, rng
        self.sensor_dim = cfg.sensory_dim()
        self.action_dim = motor_dim + self.sensor_dim
        # k of the env the agent acts in: the phase input and its consistency check need it.
        self.sensor_every = cfg.sensor_every or get_task(cfg.task).sensor_every
        self.state_dim = (3 + (2 if cfg.sensor_phase else 0)) if cfg.sees_camera() else 0
        """Numbers appended to the image features: c, and the phase's first two when sensor_phase."""
        self.replay = SequenceReplay(capacity, pixel_shape, self.action_dim)
        self.updates = 0
        self._frames: deque = deque(maxlen=cfg.frame_stack)
        self._t = 0  # agent steps into the episode: the sensory phase
        self._torch = torch

    # ----- acting ---------------------------------------------------------------------------------
    def phase(self, t: int) -> np.ndarray:
        """The sensory phase of the state t agent steps into an episode, as the replay's `condition`
        column stores it: [1 if a^s applies at the next step (t mod k == 0), (t mod k) / k, 0]."""
        k = self.sensor_every
        return np.array([float(t % k == 0), (t % k) / k, 0.0], np.float32)

    def _state(self, camera, phase):
        """What the encoder appends to its features: c, and the phase's first two numbers when on."""
        return np.concatenate([camera, phase[..., :2]], -1) if self.cfg.sensor_phase else camera

    def _obs_tensor(self, pixels: np.ndarray, camera: np.ndarray | None):
        """Stacked frames (and camera state) of one step as a batch of one."""
        torch = self._torch
        stack = torch.as_tensor(np.concatenate(list(self._frames)), device=self.device).unsqueeze(0).float() / 255.0
        if not self.cfg.sees_camera():
            return stack
        state = self._state(np.asarray(camera, np.float32), self.phase(self._t))
        return stack, torch.as_tensor(state, device=self.device).unsqueeze(0)

    def begin_episode(self, obs: dict, training: bool) -> None:
        """Fill the frame stack with the first frame; in training, store it as an episode start."""
        self._frames.clear()
        for _ in range(self.cfg.frame_stack):
            self._frames.append(obs["pixels"])
        self._t = 0
        if training:
            self.replay.add(obs["pixels"], np.zeros(self.action_dim, np.float32), 0.0, True, self.phase(0), obs["camera"])

    def begin_evaluation(self, seed: int) -> None:
        """Evaluation acts with the policy's mean: it draws no random numbers."""

    def act(self, obs: dict, sensor_due: bool, mode: str) -> np.ndarray:
        """[motor] or [motor, sensory]; uniform motor actions (and seed_sensory_action) while seeding."""
        if self.cfg.sensor_phase and sensor_due != bool(self._t % self.sensor_every == 0):
            raise RuntimeError(f"sensory phase out of step with the env at agent step {self._t} (k={self.sensor_every})")
        if mode == "seed":
            motor = self.rng.uniform(-1, 1, self.motor_dim).astype(np.float32)
            return np.concatenate([motor, self.seed_sensory_action()])
        action = self.policy_action(self._obs_tensor(obs["pixels"], obs["camera"]), deterministic=(mode == "eval"))
        return action.squeeze(0).cpu().numpy().astype(np.float32)

    def policy_action(self, obs, deterministic: bool):
        """A (1, action_dim) tensor of the learner's action for one observation (its mean when deterministic)."""
        raise NotImplementedError

    def seed_sensory_action(self) -> np.ndarray:
        """The sensory part of a seeding action: a still camera."""
        return np.zeros(self.sensor_dim, np.float32)

    def observe(self, obs: dict, action: np.ndarray, reward: float, info: dict, training: bool) -> None:
        """Push the new frame on the stack; in training, store the step."""
        self._frames.append(obs["pixels"])
        self._t += 1
        if training:
            self.replay.add(obs["pixels"], np.asarray(action, np.float32), reward, False, self.phase(self._t), obs["camera"])

    def end_episode(self, obs: dict, training: bool) -> dict[str, float]:
        """Nothing to close: the agent learns from the replay only."""
        return {}

    # ----- learning -------------------------------------------------------------------------------
    def sample_transitions(self, batch: int, nstep: int = 1, gamma: float = 1.0, next_k: int | None = None,
                           step_obs: bool = False) -> dict[str, Any]:
        """(s_t, a_t, R_t, s_{t+k}) from the replay's n-step transitions (harness/replay.py
        sample_transitions), k = next_k or nstep, with the states the features append.

        Returns uint8 stacks (B, stack*C, H, W) for s and s' (and s_{t+1} as `step_obs` when asked),
        their states (camera and phase), the action, the n-step return and discount gamma^n, and
        weight 0 where the window crosses an episode start (no transition there).
        """
        t = self.replay.sample_transitions(batch, self.cfg.frame_stack, self.rng, nstep, gamma)
        k = nstep if next_k is None else next_k
        state = lambda j: self._state(self.replay.camera[t.row(j)], self.replay.condition[t.row(j)])  # noqa: E731
        out = {"obs": t.stack(0), "next_obs": t.stack(k), "camera": state(0), "next_camera": state(k),
               "action": t.action, "reward": t.reward, "discount": t.discount, "weight": t.weight}
        if step_obs:
            out.update(step_obs=t.stack(1), step_camera=state(1))
        return out

    def train_step(self) -> dict[str, float]:
        """One gradient update on a fresh batch; returns its scalars."""
        raise NotImplementedError

    def train(self, updates: int) -> dict[str, float]:
        """`updates` steps on fresh batches; each scalar is averaged over the steps that report it."""
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        for _ in range(updates):
            for k, v in self.train_step().items():
                sums[k] = sums.get(k, 0.0) + v
                counts[k] = counts.get(k, 0) + 1
            self.updates += 1
        return {k: v / counts[k] for k, v in sums.items()}


class DrqAgent(PixelAgent):
    """DrQ / MF-multiview / MF-joint behind the trainer's agent interface."""

    metrics: tuple[str, ...] = ("critic_loss", "actor_loss", "alpha_loss", "entropy", "alpha", "batch_reward")
    """harness.sac.SAC.update's scalars, each averaged over the updates that report it."""

    def __init__(self, cfg: DrqConfig, motor_dim: int, pixel_shape: tuple[int, int, int], capacity: int,
                 device, rng: np.random.Generator, split_heads: bool = False):
        from harness.precision import describe, resolve_precision
        from harness.sac import SAC

        super().__init__(cfg, motor_dim, pixel_shape, capacity, device, rng)
        channels, size = pixel_shape[0], pixel_shape[-1]
        self.encoder = make_encoder(channels * cfg.frame_stack, cfg.encoder_depth, cfg.feature_dim, size, cfg.sees_camera(),
                                    extra=self.state_dim)
        self.autocast_dtype = resolve_precision(cfg.precision, device)
        print(f"[precision] encoder, critic and actor updates in {describe(cfg.precision, device)}", flush=True)
        split = (motor_dim, self.sensor_dim) if split_heads else None
        self.sac = SAC(self.encoder.out_dim, self.action_dim, cfg.sac, encoder=self.encoder, action_split=split,
                       device=device, autocast_dtype=self.autocast_dtype)
        drq_weight_init(self.sac)  # encoder head, actor and critics
        self.sac.sync_targets()

    def policy_action(self, obs, deterministic: bool):
        """SAC's sample, or tanh(mean) when deterministic."""
        return self.sac.act(obs, deterministic=deterministic)

    def _views(self, pixels, camera, n: int) -> list:
        views = [to_unit(random_shift(pixels, self.cfg.image_pad)) for _ in range(n)]
        return [(v, camera) for v in views] if self.cfg.sees_camera() else views

    def sac_batch(self, batch: int) -> tuple[dict, list, list]:
        """A SAC batch on the device with its M views of s and K views of s'."""
        torch = self._torch
        t = self.sample_transitions(batch)
        dev = self.device
        obs = torch.as_tensor(t["obs"], device=dev)  # uint8: _views shifts, then scales
        nxt = torch.as_tensor(t["next_obs"], device=dev)
        cam, next_cam = (torch.as_tensor(t[k], device=dev) for k in ("camera", "next_camera"))
        tensors = {k: torch.as_tensor(t[k], device=dev) for k in ("action", "reward", "weight")}
        tensors["not_done"] = torch.ones_like(tensors["reward"])  # DMC and Jaco end by time limit only
        return tensors, self._views(obs, cam, self.cfg.m_critic), self._views(nxt, next_cam, self.cfg.k_target)

    def update(self, batch: dict, obs_views: list, next_views: list) -> dict[str, float]:
        """One SAC step on a sampled batch."""
        return self.sac.update(batch, obs_views, next_views)

    def train_step(self) -> dict[str, float]:
        return self.update(*self.sac_batch(self.cfg.sac.batch))

    # ----- checkpointing --------------------------------------------------------------------------
    def checkpoint(self) -> dict:
        return {"sac": self.sac.checkpoint(), "updates": self.updates, "replay_rows": self.replay.total}

    def restore(self, state: dict) -> None:
        self.sac.restore(state["sac"])
        self.updates = state["updates"]


def build_drq(ctx):
    """DrQ and MF-multiview (the 6-channel env does the rest): motor actions only."""
    if ctx.cfg.joint:
        raise ValueError("joint=true is MF-joint (--method mf_joint); DrQ on a fixed view has no sensory action")
    return DrqAgent(ctx.cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng)


def build_mf_joint(ctx):
    """MF-joint: one DrQ actor for [a^m, a^s] on [z_t; c_t]."""
    if not ctx.cfg.joint:
        raise ValueError("mf_joint needs joint=true (its presets set it)")
    return DrqAgent(ctx.cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng)


_SMALL = {"total_env_steps": 100_000, "seed_env_steps": 2000, "train_every": 2, "updates_per_train": 1,
          "eval_every_env_steps": 10_000, "eval_episodes": 5, "render_quality": "fast",
          "checkpoint_every_env_steps": 10_000, "threads": 1, "replay_capacity": 100_000,
          "encoder_depth": 16, "sac": {"hidden": 256, "batch": 64}}
_SMOKE = {"total_env_steps": 1200, "seed_env_steps": 400, "train_every": 10, "updates_per_train": 1,
          "eval_every_env_steps": 600, "eval_episodes": 1, "render_quality": "fast", "checkpoint_every_env_steps": 400,
          "threads": 1, "encoder_depth": 8, "feature_dim": 16, "sac": {"hidden": 32, "batch": 8}}
# paper: DrQ's published settings (baselines.md §2.1) at the paper's 64x64, 1M env steps as MOSER;
# one update per agent step after 1000 seed agent steps.
_PAPER = {"train_every": 1, "updates_per_train": 1, "seed_env_steps": 2000, "replay_capacity": 100_000}

DRQ_PRESETS: dict[str, dict[str, Any]] = {"paper": _PAPER, "small": _SMALL, "smoke": _SMOKE}
MF_JOINT_PRESETS: dict[str, dict[str, Any]] = {name: {**p, "joint": True, "sensor_phase": True}
                                                for name, p in DRQ_PRESETS.items()}
