"""Soft actor-critic (Haarnoja et al. 2018): the one SAC of the harness.

It serves MOSER's sensory policy (moser/sensory_sac.py, on the 3-d camera state), the DrQ family's
motor SAC (baselines/drq.py: a conv encoder trained by the critic, random-shift views, K/M
averaging), MF-joint and SUGARL (a joint [motor, sensory] action; SUGARL's critic sums a motor head on
(s, a^m) and a sensory head on (s, a^s), and its actor has one head per part) and the Fig. 1 state teacher. One update is: critic step, then (every
`actor_update_every` critic steps) actor and temperature steps, then (every `target_update_every`)
a Polyak step of the target critics and target encoder.

    target  y = r + gamma * not_done * (min_twins Q_target(s', a') - alpha * log pi(a'|s')),  a' ~ pi(.|s')
    critic  sum over twins (and over the M views of s) of mean (Q(s, a) - y)^2,  y averaged over K views of s'
    actor   mean(alpha * log pi(a|s) - min_twins Q(s, a)),  a ~ pi(.|s) reparameterised, features detached
    alpha   mean(alpha * (-log pi(a|s) - target_entropy))
With an action split (SUGARL), each part's critic head takes its own min over the twins and Q is their sum.
"""
from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F
from torch import nn

from harness.config import SacConfig
from harness.nets import mlp
from harness.precision import autocast, upcast


def tanh_gaussian_log_prob(pre: torch.Tensor, mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log density of tanh(pre) for pre ~ N(mu, exp(log_std)^2), summed over the last axis."""
    log_prob = (-0.5 * ((pre - mu) / log_std.exp()).pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    # log(1 - tanh(x)^2) written stably.
    return log_prob - (2 * (math.log(2) - pre - F.softplus(-2 * pre))).sum(-1)


class SquashedGaussianActor(nn.Module):
    """pi(a | s): tanh-squashed diagonal Gaussian, log-std bounded by tanh rescaling.

    action_split: sizes of consecutive action parts, each with its own MLP head on the shared
    input (SUGARL's ActiveActor: motor and sensory heads on one trunk); None: one MLP.
    """

    def __init__(self, obs_dim: int, action_dim: int, hidden: int, log_std_min: float, log_std_max: float,
                 layers: int = 2, autocast_dtype: torch.dtype | None = None, action_split: tuple[int, ...] | None = None):
        super().__init__()
        if action_split is None:
            self.net = mlp(obs_dim, hidden, layers, 2 * action_dim, act=nn.ReLU)
        else:
            self.heads = nn.ModuleList(mlp(obs_dim, hidden, layers, 2 * d, act=nn.ReLU) for d in action_split)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max
        self.autocast_dtype = autocast_dtype
        """torch.bfloat16: the MLP runs under autocast and its output is cast back to fp32."""

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        with autocast(obs.device, self.autocast_dtype):
            outs = [self.net(obs)] if hasattr(self, "net") else [head(obs) for head in self.heads]
        parts = [upcast(out).chunk(2, -1) for out in outs]
        mu, raw = torch.cat([m for m, _ in parts], -1), torch.cat([r for _, r in parts], -1)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(raw) + 1)
        return mu, log_std

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised action in (-1, 1) and its log-probability (tanh Jacobian included)."""
        mu, log_std = self(obs)
        noise = torch.randn(mu.shape, device=mu.device, dtype=mu.dtype, generator=generator)
        pre = mu + log_std.exp() * noise
        return torch.tanh(pre), tanh_gaussian_log_prob(pre, mu, log_std)


class PartwiseCritic(nn.Module):
    """Q(s, a) as one output per action part, each from its own MLP on (s, that part only):
    SUGARL's motor head Q_m(z, a^m) and sensory head Q_s(z, a^s). Output (B, parts)."""

    def __init__(self, obs_dim: int, action_split: tuple[int, ...], hidden: int, layers: int):
        super().__init__()
        self.bounds = [sum(action_split[:i]) for i in range(len(action_split) + 1)]
        self.parts = nn.ModuleList(mlp(obs_dim + d, hidden, layers, 1, act=nn.ReLU) for d in action_split)

    def forward(self, feat: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([net(torch.cat([feat, action[..., lo:hi]], -1))
                          for net, lo, hi in zip(self.parts, self.bounds, self.bounds[1:])], -1)


def _mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor | None) -> torch.Tensor:
    if weight is None:
        return F.mse_loss(pred, target)
    return (weight * (pred - target).pow(2)).sum() / weight.sum().clamp(min=1.0)


class SAC(nn.Module):
    """Twin critics Q(s, a) with targets, a squashed-Gaussian actor and a learned temperature.

    encoder: optional module obs -> (B, obs_dim) features; the critic loss trains it, the actor
    sees its output detached, and a Polyak-averaged copy feeds the target critics (DrQ).
    action_split: sizes of consecutive action parts (SUGARL: (motor, sensory)). Each part has its
    own critic MLP on (s, that part) and its own actor head; Q is the sum over parts of each part's
    min over the twins. None: one critic MLP on (s, a) and one actor MLP.
    autocast_dtype: torch.bfloat16 runs the encoder, critics and actor under autocast
    (harness/precision.py) and casts their outputs to fp32, so targets, losses, log-probabilities
    and the temperature stay fp32; None (the default) is plain fp32.
    """

    def __init__(self, obs_dim: int, action_dim: int, cfg: SacConfig, encoder: nn.Module | None = None,
                 action_split: tuple[int, ...] | None = None, device: str | torch.device = "cpu",
                 autocast_dtype: torch.dtype | None = None):
        super().__init__()
        if action_split is not None and (sum(action_split) != action_dim or min(action_split) < 1):
            raise ValueError(f"action_split {action_split} must be positive sizes summing to action_dim {action_dim}")
        self.cfg, self.action_dim, self.action_split = cfg, action_dim, action_split
        self.autocast_dtype = autocast_dtype
        self.target_entropy = -float(action_dim) if cfg.target_entropy is None else float(cfg.target_entropy)
        self.encoder = encoder
        self.encoder_target = copy.deepcopy(encoder) if encoder is not None else None
        self.actor = SquashedGaussianActor(obs_dim, action_dim, cfg.hidden, cfg.log_std_min, cfg.log_std_max, cfg.layers,
                                           autocast_dtype, action_split)
        if action_split is None:
            self.q1, self.q2, self.q1_target, self.q2_target = (
                mlp(obs_dim + action_dim, cfg.hidden, cfg.layers, 1, act=nn.ReLU) for _ in range(4))
        else:
            self.q1, self.q2, self.q1_target, self.q2_target = (
                PartwiseCritic(obs_dim, action_split, cfg.hidden, cfg.layers) for _ in range(4))
        self.sync_targets()
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.init_alpha)))
        self.to(device)
        self.device = torch.device(device)
        critic_params = [*self.q1.parameters(), *self.q2.parameters()]
        if encoder is not None:
            critic_params += list(encoder.parameters())
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(critic_params, lr=cfg.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.updates = 0

    def sync_targets(self) -> None:
        """Set the target critics (and the target encoder) to the online ones: at construction, and
        after a caller re-initialises the online networks (DrQ's init)."""
        pairs = [(self.q1, self.q1_target), (self.q2, self.q2_target)]
        if self.encoder is not None:
            pairs.append((self.encoder, self.encoder_target))
        for net, target in pairs:
            target.load_state_dict(net.state_dict())

    @property
    def alpha(self) -> float:
        return self.log_alpha.exp().item()

    def features(self, obs, target: bool = False) -> torch.Tensor:
        """Encoder output (the target encoder's when `target`), or obs itself without an encoder."""
        encoder = self.encoder_target if target else self.encoder
        return obs if encoder is None else self._run(encoder, obs)

    def _run(self, net: nn.Module, x):
        """net(x) under the update's autocast, as fp32."""
        with autocast(self.device, self.autocast_dtype):
            return upcast(net(x))

    def q_parts(self, net: nn.Module, feat: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """One critic's outputs (B, parts), fp32: a part's head sees only its own action part."""
        with autocast(self.device, self.autocast_dtype):
            out = net(feat, action) if self.action_split is not None else net(torch.cat([feat, action], -1))
        return upcast(out)

    def q_value(self, feat: torch.Tensor, action: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Q(s, a): per part the min over the twins, summed over parts."""
        nets = (self.q1_target, self.q2_target) if target else (self.q1, self.q2)
        return torch.min(self.q_parts(nets[0], feat, action), self.q_parts(nets[1], feat, action)).sum(-1)

    @torch.no_grad()
    def act(self, obs, deterministic: bool = False, generator: torch.Generator | None = None) -> torch.Tensor:
        """Actions for a batch of observations: samples, or tanh(mean) when deterministic."""
        feat = self.features(obs)
        if deterministic:
            return torch.tanh(self.actor(feat)[0])
        return self.actor.sample(feat, generator)[0]

    def soft_target(self, next_views: list, reward: torch.Tensor, not_done: torch.Tensor) -> torch.Tensor:
        """y averaged over the K views of s' (K = 1 without augmentation)."""
        with torch.no_grad():
            targets = []
            for next_obs in next_views:
                next_action, next_logp = self.actor.sample(self.features(next_obs))
                target_q = self.q_value(self.features(next_obs, target=True), next_action, target=True)
                targets.append(reward + not_done * self.cfg.gamma * (target_q - self.log_alpha.exp() * next_logp))
            return torch.stack(targets).mean(0)

    def critic_loss(self, batch: dict, obs_views: list | None = None, next_views: list | None = None) -> torch.Tensor:
        """Soft Bellman error of both critics, summed over the M views of s (M = 1 by default)."""
        obs_views = [batch["obs"]] if obs_views is None else obs_views
        next_views = [batch["next_obs"]] if next_views is None else next_views
        target = self.soft_target(next_views, batch["reward"], batch["not_done"])
        weight = batch.get("weight")
        loss = 0.0
        for obs in obs_views:
            feat = self.features(obs)
            for q in (self.q1, self.q2):
                loss = loss + _mse(self.q_parts(q, feat, batch["action"]).sum(-1), target, weight)
        return loss

    @torch.enable_grad()  # callers may act under no_grad
    def update(self, batch: dict, obs_views: list | None = None, next_views: list | None = None) -> dict[str, float]:
        """One SAC step on a batch of tensors: obs, action, reward, next_obs, not_done (weight optional)."""
        scalars = {}
        critic_loss = self.critic_loss(batch, obs_views, next_views)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        if self.updates % self.cfg.actor_update_every == 0:
            with torch.no_grad():
                feat = self.features(batch["obs"] if obs_views is None else obs_views[0])
            action, logp = self.actor.sample(feat)
            actor_loss = (self.log_alpha.exp().detach() * logp - self.q_value(feat, action)).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()

            alpha_loss = (self.log_alpha.exp() * (-logp.detach() - self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            scalars = {"actor_loss": actor_loss.item(), "alpha_loss": alpha_loss.item(), "entropy": -logp.mean().item()}

        if self.updates % self.cfg.target_update_every == 0:
            with torch.no_grad():
                pairs = [(self.q1, self.q1_target), (self.q2, self.q2_target)]
                if self.encoder is not None:
                    pairs.append((self.encoder, self.encoder_target))
                for net, target in pairs:
                    for p, tp in zip(net.parameters(), target.parameters()):
                        tp.lerp_(p, self.cfg.tau)
        self.updates += 1
        # Actor scalars only on the steps that updated the actor.
        return {"critic_loss": critic_loss.item(), **scalars, "alpha": self.alpha,
                "batch_reward": batch["reward"].mean().item()}

    def checkpoint(self) -> dict:
        """Networks, optimisers and the update counter."""
        return {"nets": self.state_dict(), "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "alpha_opt": self.alpha_opt.state_dict(), "updates": self.updates}

    def restore(self, state: dict) -> None:
        self.load_state_dict(state["nets"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.updates = state.get("updates", 0)
