"""The motor policy: a Dreamer actor-critic trained only inside the world model (§4.3).

The actor is trained by backpropagating lambda-returns through the imagined dynamics (as the
release does for continuous actions); the critic regresses the same returns. Shared by MOSER
and the model-based baselines.
"""
from __future__ import annotations

import contextlib
import math

import torch
import torch.nn.functional as F
from torch import nn

from moser.config import MotorConfig
from harness.nets import mlp
from harness.precision import autocast, upcast
from moser.rssm import RSSM, State
from harness.timing import section


class TanhNormalActor(nn.Module):
    """pi_m(a | s): tanh of a Gaussian with a soft-bounded mean and softplus std (Dreamer v1)."""

    def __init__(self, feat: int, action_dim: int, cfg: MotorConfig):
        super().__init__()
        self.net = mlp(feat, cfg.units, cfg.actor_layers, 2 * action_dim)
        self.raw_init_std = math.log(math.exp(cfg.init_std) - 1)
        self.min_std = cfg.min_std

    def forward(self, feat: torch.Tensor, deterministic: bool = False, mode_samples: int = 100,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """An action sample, or (deterministic) the mode estimate; `generator` feeds the mode's samples."""
        mean, raw_std = upcast(self.net(feat)).chunk(2, -1)
        mean = 5.0 * torch.tanh(mean / 5.0)
        std = F.softplus(raw_std + self.raw_init_std) + self.min_std
        if deterministic:
            return self._mode(mean, std, mode_samples, generator)
        return torch.tanh(mean + std * torch.randn_like(mean))

    @staticmethod
    def _mode(mean: torch.Tensor, std: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """The most likely of n samples under the tanh-transformed density (the release's mode).

        tanh(mean) is not the mode once std is large: the density then piles up near +-1, where
        a policy trained by sampling actually acts.
        """
        pre = mean + std * torch.randn(n, *mean.shape, device=mean.device, dtype=mean.dtype, generator=generator)
        log_prob = (-0.5 * ((pre - mean) / std).pow(2) - std.log()).sum(-1)
        log_prob = log_prob - (2 * (math.log(2) - pre - F.softplus(-2 * pre))).sum(-1)  # tanh Jacobian
        best = log_prob.argmax(0)  # (batch,)
        chosen = pre.gather(0, best.view(1, -1, 1).expand(1, *mean.shape)).squeeze(0)
        return torch.tanh(chosen)


def lambda_returns(reward: torch.Tensor, value: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """TD(lambda) targets R_0..R_{H-1} from rewards r_0..r_{H-1} and values V(s_0)..V(s_H)."""
    horizon = reward.shape[0]
    out = []
    last = value[horizon]
    for t in reversed(range(horizon)):
        last = reward[t] + gamma * ((1 - lam) * value[t + 1] + lam * last)
        out.append(last)
    return torch.stack(out[::-1])


@contextlib.contextmanager
def frozen(*modules: nn.Module):
    """Stop parameter gradients of `modules` while still backpropagating through them."""
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class MotorActorCritic(nn.Module):
    """Actor and value network over model features, with their optimisers."""

    def __init__(self, feat: int, action_dim: int, cfg: MotorConfig, autocast_dtype: torch.dtype | None = None):
        super().__init__()
        self.cfg = cfg
        self.autocast_dtype = autocast_dtype
        """torch.bfloat16: the imagination and both nets' forwards run under autocast; None: fp32."""
        self.actor = TanhNormalActor(feat, action_dim, cfg)
        self.critic = mlp(feat, cfg.units, cfg.critic_layers, 1)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)

    def value(self, feat: torch.Tensor) -> torch.Tensor:
        return upcast(self.critic(feat).squeeze(-1))

    def train_step(self, rssm: RSSM, reward_head: nn.Module, start: State) -> dict[str, float]:
        """Imagine H steps from every posterior state in `start` (N, ...) and update both nets.

        One critic forward serves both losses: the actor's gradient flows through V(s) into the
        imagined states (never into the critic: backward(inputs=actor parameters)), and the
        critic's loss on V(s_0..s_{H-1}) reaches only the critic's parameters (backward(inputs=
        critic parameters) stops at the features, as feat.detach() did).
        """
        start = {k: v.detach() for k, v in start.items()}
        actor_params = [p for p in self.actor.parameters() if p.requires_grad]
        critic_params = [p for p in self.critic.parameters() if p.requires_grad]
        with section("motor.imagine"), frozen(rssm, reward_head), autocast(start["deter"].device, self.autocast_dtype):
            states, _ = rssm.imagine(self.actor, start, self.cfg.horizon)
            feat = rssm.feat(states)  # (H+1, N, F)
            reward = upcast(reward_head(feat[1:]).squeeze(-1))
            value = self.value(feat)
            returns = lambda_returns(reward, value, self.cfg.gamma, self.cfg.lam)
            weight = self.cfg.gamma ** torch.arange(self.cfg.horizon, device=feat.device, dtype=feat.dtype).unsqueeze(-1)
            actor_loss = -(weight * returns).mean()
        if not torch.isfinite(actor_loss):
            raise FloatingPointError(f"motor actor loss is {actor_loss.item()}")
        target = returns.detach()
        critic_loss = 0.5 * (weight * (value[:-1] - target).pow(2)).mean()
        # The critic's backward runs first and keeps the graph; the actor's then frees it as it goes.
        with section("motor.critic_backward"):
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward(inputs=critic_params, retain_graph=True)
        with section("motor.actor_backward"):
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward(inputs=actor_params)
        with section("motor.actor_step"):
            actor_norm = nn.utils.clip_grad_norm_(self.actor.parameters(), self.cfg.grad_clip)
            self.actor_opt.step()
        with section("motor.critic_step"):
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.cfg.grad_clip)
            self.critic_opt.step()
        return {"actor_loss": actor_loss.item(), "critic_loss": critic_loss.item(), "actor_grad_norm": actor_norm.item(),
                "imag_reward": reward.mean().item(), "imag_return": returns[0].mean().item()}

    def checkpoint(self) -> dict:
        return {"nets": self.state_dict(), "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict()}

    def restore(self, state: dict) -> None:
        self.load_state_dict(state["nets"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
