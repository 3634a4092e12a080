"""DrQ-v2 (Yarats et al. 2021, facebookresearch/drqv2 drqv2.py) on the one trainer: the field's
standard fixed-camera model-free baseline, and SUGARL's backbone (baselines/sugarl.py).

    encoder  DrQ's conv stack (baselines/drq.py make_convs) on pixels / 255 - 0.5, no head; trained
             by the critic loss only
    actor    its own trunk Linear(conv maps -> feature_dim) + LayerNorm + tanh on the detached conv
             maps, then one ReLU MLP head per action part (DrQ-v2: one; SUGARL: motor and sensory),
             tanh mean, a truncated normal of the scheduled std (linear in agent steps)
    critic   its own trunk, twin Q heads per action part (harness/sac.py PartwiseCritic; the twin
             min is taken per part and the parts summed), a Polyak target critic; no target encoder
    target   y = R_t + gamma^n min(Q1', Q2')(s_{t+n}, a'),  a' = the actor's mean at s_{t+n} plus
             noise of the scheduled std clipped at std_clip; R_t the n-step return (harness/replay.py)
    update   one random shift of s and one of s' (pad 4), critic and encoder step, actor step on the
             detached conv maps, target step; one update every 2 agent steps (the run's train_every)
The joint camera method built on it (sugarl_camera) appends its state (camera, sensory phase) to
each trunk's output. docs/baselines.md has the fidelity table, with file and line of the original.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.drq import PixelAgent, PixelConfig, drq_weight_init, make_convs, random_shift, to_unit

# facebookresearch/drqv2 cfgs/config.yaml (nstep 3, batch_size 256) and cfgs/task/medium.yaml
# (stddev_schedule linear(1.0,0.1,500000)): cheetah_run, reacher_easy, quadruped_run and
# reach_duplo are medium tasks; walker_walk is easy (easy.yaml: linear(1.0,0.1,100000)) and
# overrides nstep 1 and batch_size 512 (walker_walk.yaml). Schedules count agent steps.
DRQV2_DEFAULTS: dict[str, Any] = {"nstep": 3, "batch": 256, "std_schedule": (1.0, 0.1, 500_000.0)}
DRQV2_TASKS: dict[str, dict[str, Any]] = {"walker_walk": {"nstep": 1, "batch": 512, "std_schedule": (1.0, 0.1, 100_000.0)}}


@dataclass(frozen=True)
class DrqV2Config(PixelConfig):
    """A DrQ-v2 run: the run-level settings, DrQ's conv stack and shift, and DrQ-v2's DDPG."""

    lr: float = 1e-4
    """Adam learning rate of encoder, actor and critic (config.yaml lr)."""
    batch: int | None = None
    """Transitions per update; None takes DrQ-v2's value for the task (DRQV2_TASKS, else 256)."""
    nstep: int | None = None
    """n of the n-step return; None takes DrQ-v2's value for the task (walker_walk 1, else 3)."""
    std_schedule: tuple[float, float, float] | None = None
    """Exploration std (init, final, agent steps), linear in between, e.g. std_schedule=1,0.1,50000;
    None takes DrQ-v2's for the task (walker_walk 100k agent steps, else 500k)."""
    std_clip: float = 0.3
    """Clip of the target's and the actor loss's action noise (stddev_clip)."""
    feature_dim: int = 50
    """Width of the actor's and the critic's trunks (Linear + LayerNorm + tanh)."""
    hidden: int = 1024
    """Width of the two hidden layers of every actor and critic head."""
    tau: float = 0.01
    """Polyak rate of the target critic, every update (critic_target_tau)."""
    gamma: float = 0.99
    """Discount per agent step."""
    image_size: int = 84
    """Side of the fixed camera's frames (DrQ-v2: 84; the harness's other methods: 64)."""

    def resolved(self) -> tuple[int, int, tuple[float, float, float]]:
        """(nstep, batch, std_schedule) with None filled in from DrQ-v2's settings for the task."""
        task = {**DRQV2_DEFAULTS, **DRQV2_TASKS.get(self.task, {})}
        pick = lambda name: task[name] if getattr(self, name) is None else getattr(self, name)  # noqa: E731
        return int(pick("nstep")), int(pick("batch")), tuple(float(x) for x in pick("std_schedule"))

    def env_options(self, variant: str) -> dict[str, Any]:
        return {"image_size": self.image_size} if variant == "fixed" else {}

    def check(self) -> None:
        """DrQ-v2 checks (harness.config.validate calls this)."""
        nstep, batch, schedule = self.resolved()
        if nstep < 1 or batch < 1 or self.image_size < 16:
            raise ValueError(f"nstep, batch must be >= 1 and image_size >= 16; got {nstep}, {batch}, {self.image_size}")
        if len(schedule) != 3 or schedule[2] <= 0 or min(schedule[:2]) < 0:
            raise ValueError(f"std_schedule=init,final,agent_steps with stds >= 0 and steps > 0; got {schedule}")
        if self.std_clip < 0 or self.lr <= 0 or not 0 < self.tau <= 1:
            raise ValueError(f"std_clip >= 0, lr > 0 and 0 < tau <= 1 please; got {self.std_clip}, {self.lr}, {self.tau}")
        super().check()


# ----- the parts -----------------------------------------------------------------------------------
def linear_std(schedule: tuple[float, float, float], step: int) -> float:
    """DrQ-v2's linear(init, final, duration) at agent step `step` (utils.py schedule)."""
    init, final, duration = schedule
    mix = min(max(step / duration, 0.0), 1.0)
    return (1.0 - mix) * init + mix * final


def truncated_normal_sample(mu, std: float, clip: float | None, eps: float = 1e-6):
    """DrQ-v2's TruncatedNormal.sample (utils.py): mu + std * N(0, 1), the noise clipped to
    [-clip, clip] when `clip` is given, the action clamped to [-1 + eps, 1 - eps] with the
    gradient of the unclamped one (straight through)."""
    import torch

    noise = torch.randn_like(mu) * std
    if clip is not None:
        noise = noise.clamp(-clip, clip)
    x = mu + noise
    return x - x.detach() + x.clamp(-1.0 + eps, 1.0 - eps).detach()


def weighted_mean(x, weight):
    """Mean of x over the rows of weight 1 (rows of weight 0 are no transition)."""
    return (weight * x).sum() / weight.sum().clamp(min=1.0)


def weighted_std(x, weight):
    """Population std over the rows of weight 1 of x (B, D), per column."""
    w = weight[:, None]
    n = w.sum().clamp(min=1.0)
    mean = (w * x).sum(0) / n
    return ((w * (x - mean) ** 2).sum(0) / n).sqrt()


def trunk(inp: int, width: int):
    """Linear -> LayerNorm -> tanh: the trunk of DrQ-v2's actor and critic and of SUGARL's inverse model."""
    from torch import nn

    return nn.Sequential(nn.Linear(inp, width), nn.LayerNorm(width), nn.Tanh())


def make_nets(repr_dim: int, state_dim: int, split: tuple[int, ...], feature_dim: int, hidden: int):
    """(actor, critic): DrQ-v2's Actor and Critic (SUGARL's ActiveActor and ActiveCritic for two parts)."""
    import torch
    from torch import nn

    from harness.nets import mlp
    from harness.sac import PartwiseCritic

    def features(net, rep, state):
        h = net.trunk(rep)
        return h if state is None else torch.cat([h, state], -1)

    class Actor(nn.Module):
        def __init__(self):
            super().__init__()
            self.trunk = trunk(repr_dim, feature_dim)
            self.heads = nn.ModuleList(mlp(feature_dim + state_dim, hidden, 2, d, act=nn.ReLU) for d in split)

        def pre_tanh(self, rep, state=None):
            """Each head's output before the tanh, parts in order."""
            h = features(self, rep, state)
            return torch.cat([head(h) for head in self.heads], -1)

        def forward(self, rep, state=None):
            """The policy's mean in (-1, 1): tanh of each head's output, parts in order."""
            return torch.tanh(self.pre_tanh(rep, state))

    class Critic(nn.Module):
        def __init__(self):
            super().__init__()
            self.trunk = trunk(repr_dim, feature_dim)
            self.q1, self.q2 = (PartwiseCritic(feature_dim + state_dim, split, hidden, 2) for _ in range(2))

        def forward(self, rep, state, action):
            """(Q1, Q2), each (B, parts): one output per action part."""
            h = features(self, rep, state)
            return self.q1(h, action), self.q2(h, action)

    return Actor(), Critic()


def make_pixel_encoder(in_channels: int, depth: int, image_size: int):
    """DrQ-v2's encoder: the conv stack on pixels in [0, 1] minus 0.5 (drqv2.py Encoder: obs / 255 - 0.5);
    its `repr_dim` is the size of the flattened conv maps."""
    from torch import nn

    class DrqV2Encoder(nn.Module):
        def __init__(self):
            super().__init__()
            self.convs, self.repr_dim = make_convs(in_channels, depth, image_size)

        def forward(self, pixels):
            return self.convs(pixels - 0.5)

    return DrqV2Encoder()


# ----- the agent ---------------------------------------------------------------------------------------
class DrqV2Agent(PixelAgent):
    """DrQ-v2 behind the trainer's agent interface; SUGARL (baselines/sugarl.py) extends it."""

    metrics: tuple[str, ...] = ("critic_loss", "actor_loss", "batch_reward", "explore_std", "actor_saturation",
                                "actor_spread")
    """train.csv columns beyond the trainer's own: the batch's mean return, the exploration std; the share
    of the actor's mean outputs at |mu| > 0.99 (tanh passes under 2% of the critic's gradient there) and
    the spread of the mean over the batch's states (its std per action dim over the rows that are
    transitions, averaged over dims). A
    bang-bang policy that learned is saturated with a spread near 1; saturated with a spread near 0, the
    actor is one constant action, with no gradient to leave it (scripts/diagnose_ddpg.py)."""

    def __init__(self, cfg: DrqV2Config, motor_dim: int, pixel_shape: tuple[int, int, int], capacity: int,
                 device, rng: np.random.Generator):
        import torch

        from harness.precision import describe, resolve_precision

        super().__init__(cfg, motor_dim, pixel_shape, capacity, device, rng)
        self.nstep, self.batch, self.schedule = cfg.resolved()
        channels, size = pixel_shape[0], pixel_shape[-1]
        self.encoder = make_pixel_encoder(channels * cfg.frame_stack, cfg.encoder_depth, size)
        split = (motor_dim, self.sensor_dim) if self.sensor_dim else (motor_dim,)
        self.actor, self.critic = make_nets(self.encoder.repr_dim, self.state_dim, split, cfg.feature_dim, cfg.hidden)
        for net in (self.encoder, self.actor, self.critic):
            drq_weight_init(net, convs=True)  # utils.weight_init: orthogonal Linear and Conv2d
        self.critic_target = make_nets(self.encoder.repr_dim, self.state_dim, split, cfg.feature_dim, cfg.hidden)[1]
        self.critic_target.load_state_dict(self.critic.state_dict())
        for net in (self.encoder, self.actor, self.critic, self.critic_target):
            net.to(device)
        self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=cfg.lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)
        self.autocast_dtype = resolve_precision(cfg.precision, device)
        print(f"[precision] encoder, critic and actor updates in {describe(cfg.precision, device)}", flush=True)
        self.agent_steps = 0
        """Training agent steps observed (DrQ-v2's global_step): the std schedule's clock."""

    # ----- acting ---------------------------------------------------------------------------------
    def std(self) -> float:
        """The exploration std at the current agent step."""
        return linear_std(self.schedule, self.agent_steps)

    def _run(self, net, *args):
        """net(*args) under the run's autocast, outputs as fp32."""
        from harness.precision import autocast, upcast

        with autocast(self.device, self.autocast_dtype):
            out = net(*args)
        return tuple(upcast(o) for o in out) if isinstance(out, tuple) else upcast(out)

    def policy_action(self, obs, deterministic: bool):
        """The actor's mean, or a sample of the scheduled std (unclipped noise, DrQ-v2's act)."""
        torch = self._torch
        pixels, state = obs if self.state_dim else (obs, None)
        with torch.no_grad():
            mu = self._run(self.actor, self._run(self.encoder, pixels), state)
            return mu if deterministic else truncated_normal_sample(mu, self.std(), None)

    def observe(self, obs: dict, action: np.ndarray, reward: float, info: dict, training: bool) -> None:
        super().observe(obs, action, reward, info, training)
        if training:
            self.agent_steps += 1

    # ----- learning -------------------------------------------------------------------------------
    def transitions(self) -> dict[str, Any]:
        """The numpy batch of one update: n-step transitions bootstrapping from s_{t+n}."""
        return self.sample_transitions(self.batch, self.nstep, self.cfg.gamma)

    def to_device(self, t: dict[str, Any]) -> dict[str, Any]:
        """The batch as tensors, every pixel stack (a key ending in 'obs') shifted once at random, in [0, 1]."""
        torch = self._torch
        out = {}
        for key, value in t.items():
            x = torch.as_tensor(value, device=self.device)
            out[key] = to_unit(random_shift(x, self.cfg.image_pad)) if key.endswith("obs") else x
        return out

    def train_step(self) -> dict[str, float]:
        return self.update(self.to_device(self.transitions()))

    def states(self, batch: dict, key: str):
        """The state appended after the trunks for batch[key] (camera and phase), or None."""
        return batch[key] if self.state_dim else None

    def shaped_reward(self, batch: dict, rep, next_rep) -> tuple[Any, dict[str, float]]:
        """The reward of the TD target and its scalars (DrQ-v2: the n-step return; SUGARL adds r_sm)."""
        return batch["reward"], {}

    def td_target(self, reward, discount, next_rep, next_state):
        """y = reward + discount * sum over parts of min(Q1', Q2')(s', a'), a' = mean + clipped noise."""
        torch = self._torch
        with torch.no_grad():
            mu = self._run(self.actor, next_rep, next_state)
            next_action = truncated_normal_sample(mu, self.std(), self.cfg.std_clip)
            q1, q2 = self._run(self.critic_target, next_rep, next_state, next_action)
            return reward + discount * torch.min(q1, q2).sum(-1)

    def update(self, batch: dict) -> dict[str, float]:
        """One DrQ-v2 update (drqv2.py update): critic and encoder, then actor, then the target critic."""
        torch = self._torch
        weight, state = batch["weight"], self.states(batch, "camera")
        rep = self._run(self.encoder, batch["obs"])
        with torch.no_grad():
            next_rep = self._run(self.encoder, batch["next_obs"])
        reward, scalars = self.shaped_reward(batch, rep, next_rep)
        target = self.td_target(reward, batch["discount"], next_rep, self.states(batch, "next_camera"))
        q1, q2 = self._run(self.critic, rep, state, batch["action"])
        critic_loss = weighted_mean((q1.sum(-1) - target) ** 2, weight) + weighted_mean((q2.sum(-1) - target) ** 2, weight)
        self.encoder_opt.zero_grad(set_to_none=True)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.encoder_opt.step()

        rep = rep.detach()  # the actor's trunk learns from the actor loss, the convs from the critic only
        mu = self._run(self.actor, rep, state)
        action = truncated_normal_sample(mu, self.std(), self.cfg.std_clip)
        a1, a2 = self._run(self.critic, rep, state, action)
        actor_loss = -weighted_mean(torch.min(a1, a2).sum(-1), weight)
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        with torch.no_grad():
            for p, tp in zip(self.critic.parameters(), self.critic_target.parameters()):
                tp.lerp_(p, self.cfg.tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "explore_std": self.std(),
                "batch_reward": weighted_mean(batch["reward"], weight).item(),
                "actor_saturation": weighted_mean((mu.detach().abs() > 0.99).float().mean(-1), weight).item(),
                "actor_spread": weighted_std(mu.detach(), weight).mean().item(), **scalars}

    # ----- checkpointing --------------------------------------------------------------------------
    NETS = ("encoder", "actor", "critic", "critic_target", "encoder_opt", "actor_opt", "critic_opt")

    def checkpoint(self) -> dict:
        return {**{k: getattr(self, k).state_dict() for k in self.NETS}, "updates": self.updates,
                "agent_steps": self.agent_steps, "replay_rows": self.replay.total}

    def restore(self, state: dict) -> None:
        for k in self.NETS:
            getattr(self, k).load_state_dict(state[k])
        self.updates, self.agent_steps = state["updates"], state["agent_steps"]


def build_drqv2(ctx):
    """DrQ-v2 on a fixed view: motor actions only."""
    return DrqV2Agent(ctx.cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng)


# paper: facebookresearch/drqv2's settings (cfgs/config.yaml and the task's cfgs/task/*.yaml:
# nstep, batch and std schedule per task), 84 px, frame stack 3, action repeat 2, one update every
# 2 agent steps after 4000 seed frames, fp32; 1M env steps as the harness's other methods.
_PAPER = {"seed_env_steps": 4000, "train_every": 2, "updates_per_train": 1, "replay_capacity": 1_000_000,
          "precision": "fp32"}
# small: 100k env steps at DrQ small's widths (encoder depth 16, hidden 256, batch 64), SUGARL's
# DMC schedule (n-step 3, std 1.0 -> 0.1 over 50k agent steps = the whole budget).
_SMALL = {**_PAPER, "total_env_steps": 100_000, "eval_every_env_steps": 10_000, "eval_episodes": 5,
          "render_quality": "fast", "checkpoint_every_env_steps": 10_000, "threads": 1, "replay_capacity": 100_000,
          "encoder_depth": 16, "hidden": 256, "batch": 64, "nstep": 3, "std_schedule": (1.0, 0.1, 50_000.0)}
_SMOKE = {**_PAPER, "total_env_steps": 1200, "seed_env_steps": 400, "train_every": 10, "eval_every_env_steps": 600,
          "eval_episodes": 1, "render_quality": "fast", "checkpoint_every_env_steps": 400, "threads": 1,
          "replay_capacity": 100_000, "image_size": 64, "encoder_depth": 8, "feature_dim": 16, "hidden": 32, "batch": 8,
          "nstep": 3, "std_schedule": (1.0, 0.1, 600.0)}

DRQV2_PRESETS: dict[str, dict[str, Any]] = {"paper": _PAPER, "small": _SMALL, "smoke": _SMOKE}
