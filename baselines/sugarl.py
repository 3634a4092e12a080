"""SUGARL (Shang & Ryoo, NeurIPS 2023; §5.1 baseline) adapted to a real movable camera.

SUGARL's sensory policy picks a foveal crop of a fixed frame. Here, as in MOSER's setting, its
sensory action moves the camera (distance, azimuth, elevation deltas every k steps, exactly as
MOSER's does); the rest is SUGARL's:
    sensorimotor reward  an inverse-dynamics net predicts a^m_t from (z_t, z_{t+1}); the reward of a
                         transition is r + scale * r_sm with r_sm = -||a^m_hat - a^m||^2 / |A^m|
                         (detached; per-task scales from SUGARL's get_sugarl_reward_scale_dmc)
    joint critic         motor and sensory Q heads (each a twin) summed into Q = Q_m + Q_s, target
                         r + gamma * (min Q_m' + min Q_s' - alpha log pi), one actor for [a^m, a^s]
The backbone is this harness's DrQ (baselines/drq.py) rather than SUGARL's DrQ-v2: one SAC
(moser/sac.py with two critic heads), one replay, one trainer. docs/baselines.md lists the differences.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from baselines.drq import MF_JOINT_PRESETS, DrqAgent, DrqConfig

# SUGARL's per-task reward scales (common/utils.py get_sugarl_reward_scale_dmc); 1.0 elsewhere.
SUGARL_REWARD_SCALE = {"walker_walk": 0.58, "cheetah_run": 0.49, "reacher_easy": 0.40}


@dataclass(frozen=True)
class SugarlConfig(DrqConfig):
    """A SUGARL run: DrQ with a joint action, two critic heads and the sensorimotor reward."""

    joint: bool = True
    reward_scale: float | None = None
    """Weight of the sensorimotor reward; None takes SUGARL's per-task scale (1.0 for tasks it lacks)."""
    inverse_hidden: int = 1024
    """Width of the inverse-dynamics net's two hidden layers."""
    inverse_lr: float = 1e-3


def sugarl_reward(predicted_motor, motor):
    """r_sm = -||a_hat - a||^2 / |A| per transition: 0 for a perfect inverse model, more negative the worse it is."""
    return -(predicted_motor - motor).pow(2).mean(-1)


class SugarlAgent(DrqAgent):
    """DrQ agent with SUGARL's joint critic and sensorimotor reward."""

    def __init__(self, cfg: SugarlConfig, motor_dim, pixel_shape, capacity, device, rng):
        import torch
        from torch import nn

        from moser.nets import mlp

        if not cfg.joint:
            raise ValueError("sugarl needs joint=true: its actor moves the camera")
        super().__init__(cfg, motor_dim, pixel_shape, capacity, device, rng, q_heads=2)
        self.scale = SUGARL_REWARD_SCALE.get(cfg.task, 1.0) if cfg.reward_scale is None else cfg.reward_scale
        self.inverse = nn.Sequential(mlp(2 * self.encoder.out_dim, cfg.inverse_hidden, 2, motor_dim, act=nn.ReLU),
                                     nn.Tanh()).to(device)
        self.inverse_opt = torch.optim.Adam(self.inverse.parameters(), lr=cfg.inverse_lr)

    def update(self, batch: dict, obs_views: list, next_views: list) -> dict[str, float]:
        """The sensorimotor reward under the current inverse model, then its own step, then SAC's."""
        torch = self._torch
        with torch.no_grad():
            z = torch.cat([self.sac.features(obs_views[0]), self.sac.features(next_views[0])], -1)
        motor = batch["action"][:, : self.motor_dim]
        with torch.enable_grad():
            predicted = self.inverse(z)
            inverse_loss = (predicted - motor).pow(2).mean()
            self.inverse_opt.zero_grad(set_to_none=True)
            inverse_loss.backward()
            self.inverse_opt.step()
        r_sm = sugarl_reward(predicted.detach(), motor)
        batch = {**batch, "reward": batch["reward"] + self.scale * r_sm}
        scalars = self.sac.update(batch, obs_views, next_views)
        return {**scalars, "inverse_loss": inverse_loss.item(), "sugarl_reward": r_sm.mean().item()}

    def checkpoint(self) -> dict:
        return {**super().checkpoint(), "inverse": self.inverse.state_dict(), "inverse_opt": self.inverse_opt.state_dict()}

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.inverse.load_state_dict(state["inverse"])
        self.inverse_opt.load_state_dict(state["inverse_opt"])


def build_sugarl(cfg, motor_dim, pixel_shape, capacity, device, rng):
    return SugarlAgent(cfg, motor_dim, pixel_shape, capacity, device, rng)


SUGARL_PRESETS: dict[str, dict[str, Any]] = {name: dict(p) for name, p in MF_JOINT_PRESETS.items()}
SUGARL_PRESETS["small"] = {**SUGARL_PRESETS["small"], "inverse_hidden": 256}
SUGARL_PRESETS["smoke"] = {**SUGARL_PRESETS["smoke"], "inverse_hidden": 32}
