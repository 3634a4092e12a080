"""The sensory policy: SAC on the normalised camera state c (§4.2, appendix Algorithm 2).

One component, fed different rewards: MOSER's intrinsic rewards, the environment reward
(MB-free), or a baseline's own. It owns a small replay of sensory transitions
(c, a^s, r^s, c', done), one per sensory block.
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from moser.config import SensoryConfig
from moser.nets import mlp


class SensoryReplay:
    """Uniform replay of sensory transitions, grown in chunks (it is tiny: 10 floats a row)."""

    def __init__(self, obs_dim: int = 3, action_dim: int = 3, capacity: int = 1_000_000):
        self.capacity = capacity
        self.size = 0
        self.next = 0
        self.data = {
            "obs": np.zeros((0, obs_dim), np.float32), "action": np.zeros((0, action_dim), np.float32),
            "reward": np.zeros((0,), np.float32), "next_obs": np.zeros((0, obs_dim), np.float32),
            "not_done": np.zeros((0,), np.float32),
        }

    def add(self, obs, action, reward: float, next_obs, done: bool) -> None:
        """Store one transition, overwriting the oldest once full."""
        if self.next >= len(self.data["obs"]):
            grow = min(self.capacity, max(1024, 2 * len(self.data["obs"]))) - len(self.data["obs"])
            for key, arr in self.data.items():
                self.data[key] = np.concatenate([arr, np.zeros((grow, *arr.shape[1:]), arr.dtype)])
        row = {"obs": obs, "action": action, "reward": reward, "next_obs": next_obs, "not_done": 0.0 if done else 1.0}
        for key, value in row.items():
            self.data[key][self.next] = value
        self.next = (self.next + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Uniform minibatch (with replacement)."""
        idx = rng.integers(0, self.size, size=batch)
        return {k: v[idx] for k, v in self.data.items()}

    def state_dict(self) -> dict:
        return {"size": self.size, "next": self.next, "data": {k: v[: max(self.size, self.next)].copy() for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.next = state["size"], state["next"]
        self.data = {k: np.asarray(v) for k, v in state["data"].items()}


class SquashedGaussianActor(nn.Module):
    """pi_s(a^s | c): tanh-squashed diagonal Gaussian, log-std bounded by tanh rescaling."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int, log_std_min: float, log_std_max: float):
        super().__init__()
        self.net = mlp(obs_dim, hidden, 2, 2 * action_dim, act=nn.ReLU)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, raw = self.net(obs).chunk(2, -1)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(raw) + 1)
        return mu, log_std

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised action in (-1, 1) and its log-probability (tanh Jacobian included)."""
        mu, log_std = self(obs)
        std = log_std.exp()
        pre = mu + std * torch.randn_like(mu)
        log_prob = (-0.5 * ((pre - mu) / std).pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        # log(1 - tanh(x)^2) written stably.
        log_prob = log_prob - (2 * (math.log(2) - pre - F.softplus(-2 * pre))).sum(-1)
        return torch.tanh(pre), log_prob


class SensorySAC(nn.Module):
    """SAC with twin critics Q(c, a^s), target critics and a learned temperature."""

    def __init__(self, cfg: SensoryConfig, obs_dim: int = 3, action_dim: int = 3, device: str | torch.device = "cpu"):
        super().__init__()
        self.cfg = cfg
        self.actor = SquashedGaussianActor(obs_dim, action_dim, cfg.hidden, cfg.log_std_min, cfg.log_std_max)
        self.q1 = mlp(obs_dim + action_dim, cfg.hidden, 2, 1, act=nn.ReLU)
        self.q2 = mlp(obs_dim + action_dim, cfg.hidden, 2, 1, act=nn.ReLU)
        self.q1_target = mlp(obs_dim + action_dim, cfg.hidden, 2, 1, act=nn.ReLU)
        self.q2_target = mlp(obs_dim + action_dim, cfg.hidden, 2, 1, act=nn.ReLU)
        self.q1_target.load_state_dict(self.q1.state_dict())
        self.q2_target.load_state_dict(self.q2.state_dict())
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.init_alpha)))
        self.to(device)
        self.device = torch.device(device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam([*self.q1.parameters(), *self.q2.parameters()], lr=cfg.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.replay = SensoryReplay(obs_dim, action_dim)

    @property
    def alpha(self) -> float:
        return self.log_alpha.exp().item()

    @torch.no_grad()
    def act(self, camera_state: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """a^s for one normalised camera state: a sample while training, tanh(mean) in evaluation."""
        obs = torch.as_tensor(np.asarray(camera_state, np.float32), device=self.device).unsqueeze(0)
        if deterministic:
            action = torch.tanh(self.actor(obs)[0])
        else:
            action, _ = self.actor.sample(obs)
        return action.squeeze(0).cpu().numpy().astype(np.float32)

    def critic_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Soft Bellman error of both critics against the target critics' soft value."""
        with torch.no_grad():
            next_action, next_logp = self.actor.sample(batch["next_obs"])
            sa_next = torch.cat([batch["next_obs"], next_action], -1)
            target_q = torch.min(self.q1_target(sa_next), self.q2_target(sa_next)).squeeze(-1) - self.log_alpha.exp() * next_logp
            target = batch["reward"] + batch["not_done"] * self.cfg.gamma * target_q
        sa = torch.cat([batch["obs"], batch["action"]], -1)
        return F.mse_loss(self.q1(sa).squeeze(-1), target) + F.mse_loss(self.q2(sa).squeeze(-1), target)

    @torch.enable_grad()  # called from inside the agent's no-grad acting code
    def update(self, batch_np: dict[str, np.ndarray]) -> dict[str, float]:
        """One SAC step (critics, actor, temperature, Polyak targets) on a minibatch."""
        batch = {k: torch.as_tensor(v, device=self.device) for k, v in batch_np.items()}
        critic_loss = self.critic_loss(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        action, logp = self.actor.sample(batch["obs"])
        sa = torch.cat([batch["obs"], action], -1)
        q = torch.min(self.q1(sa), self.q2(sa)).squeeze(-1)
        actor_loss = (self.log_alpha.exp().detach() * logp - q).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        alpha_loss = (self.log_alpha.exp() * (-logp.detach() - self.cfg.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()

        with torch.no_grad():
            for net, target in ((self.q1, self.q1_target), (self.q2, self.q2_target)):
                for p, tp in zip(net.parameters(), target.parameters()):
                    tp.lerp_(p, self.cfg.tau)
        return {"sensor_critic_loss": critic_loss.item(), "sensor_actor_loss": actor_loss.item(),
                "sensor_alpha_loss": alpha_loss.item(), "sensor_alpha": self.alpha,
                "sensor_entropy": -logp.mean().item(), "sensor_batch_reward": batch["reward"].mean().item()}

    def observe(self, obs, action, reward: float, next_obs, done: bool, rng: np.random.Generator) -> dict[str, float]:
        """Store a sensory transition and, once the replay holds a batch, update (release schedule)."""
        self.replay.add(obs, action, reward, next_obs, done)
        scalars: dict[str, float] = {}
        if self.replay.size >= self.cfg.batch:
            for _ in range(self.cfg.updates_per_block):
                scalars = self.update(self.replay.sample(self.cfg.batch, rng))
        return scalars

    def checkpoint(self) -> dict:
        """Networks, optimisers and replay."""
        return {"nets": self.state_dict(), "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "alpha_opt": self.alpha_opt.state_dict(), "replay": self.replay.state_dict()}

    def restore(self, state: dict) -> None:
        self.load_state_dict(state["nets"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.replay.load_state_dict(state["replay"])
