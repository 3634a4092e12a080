"""SUGARL (Shang & Ryoo, NeurIPS 2023), the §5.1 baseline, and this project's camera adaptation.

`sugarl`: the paper's SUGARL, as in elicassion/sugarl agent/drqv2_dmc_sugarl.py. The camera stays
fixed; the sensory action moves a fovea over the fixed frame (harness/envs/fovea.py: 84 x 84 grey,
fovea 50 px, relative shifts, 3-frame stack, 3-stack max PVM).
`sugarl_camera`: this project's own adaptation, not in the paper: the same agent whose sensory
action moves MOSER's camera (distance, azimuth, elevation deltas every k steps), with the sensory
phase in its state (baselines/drq.py DrqConfig.sensor_phase).

Both share SUGARL's parts:
    sensorimotor reward  an inverse-dynamics net predicts a^m_t from (z_t, z_{t+1}); the reward of a
                         transition is r + scale * r_sm with r_sm = -||a^m_hat - a^m||^2 / |A^m|
                         (detached; per-task scales from sugarl common/utils.py get_sugarl_reward_scale_dmc)
    critic               Q = Q_m(z, a^m) + Q_s(z, a^s), each head its own MLP and its own twin min
                         (sugarl ActiveCritic); target r + gamma * (min Q_m' + min Q_s' - alpha log pi)
    actor                motor and sensory heads on the shared encoder features (sugarl ActiveActor)
The backbone is this harness's DrQ (baselines/drq.py) rather than SUGARL's DrQ-v2: one SAC
(harness/sac.py with action_split), one replay, one trainer. docs/baselines.md lists the differences.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.drq import MF_JOINT_PRESETS, DrqAgent, DrqConfig
from harness.envs.fovea import FoveaSettings, check_fovea, fovea_pixel_shape

# SUGARL's per-task reward scales (common/utils.py get_sugarl_reward_scale_dmc: a reference return
# / 500 per task); its default branch returns 1.0 for every task it does not list (quadruped, Jaco).
SUGARL_REWARD_SCALE = {"walker_walk": 290 / 500, "cheetah_run": 245 / 500, "reacher_easy": 200 / 500}
SENSORY_KINDS = ("fovea", "camera")


@dataclass(frozen=True)
class SugarlConfig(DrqConfig):
    """A SUGARL run: DrQ with a joint action, per-part heads and the sensorimotor reward."""

    joint: bool = True
    sensory_kind: str = "fovea"
    """'fovea' (the paper's SUGARL: a crop of the fixed view) or 'camera' (sugarl_camera: moves the camera)."""
    fovea: FoveaSettings = field(default_factory=FoveaSettings)
    """The fovea variant's settings (harness/envs/fovea.py); used when sensory_kind='fovea'."""
    reward_scale: float | None = None
    """Weight of the sensorimotor reward; None takes SUGARL's per-task scale (1.0 for tasks it lacks)."""
    inverse_hidden: int = 1024
    """Width of the inverse-dynamics net's two hidden layers."""
    inverse_lr: float = 1e-3

    def sensory_dim(self) -> int:
        return 2 if self.sensory_kind == "fovea" else 3

    def sees_camera(self) -> bool:
        return self.sensory_kind == "camera"

    def env_options(self, variant: str) -> dict[str, Any]:
        return {"fovea": self.fovea} if variant == "fovea" else {}

    def check(self) -> None:
        if self.sensory_kind not in SENSORY_KINDS:
            raise ValueError(f"sensory_kind={self.sensory_kind!r} is not one of {', '.join(SENSORY_KINDS)}")
        if not self.joint:
            raise ValueError("SUGARL needs joint=true: its actor outputs the sensory action")
        if self.sensory_kind == "fovea":
            check_fovea(self.fovea)
            if self.frame_stack != 1:
                raise ValueError(f"frame_stack={self.frame_stack}: the fovea env stacks frames itself "
                                 f"(fovea.frame_stack={self.fovea.frame_stack}); keep frame_stack=1")
            if self.sensor_phase:
                raise ValueError("sensor_phase=true: the fovea moves every step, it has no sensory period")
        super().check()


def sugarl_reward(predicted_motor, motor):
    """r_sm = -||a_hat - a||^2 / |A| per transition: 0 for a perfect inverse model, more negative the worse it is."""
    return -(predicted_motor - motor).pow(2).mean(-1)


class SugarlAgent(DrqAgent):
    """DrQ agent with SUGARL's per-part heads and sensorimotor reward (fovea or camera)."""

    metrics = (*DrqAgent.metrics, "inverse_loss")

    def __init__(self, cfg: SugarlConfig, motor_dim, pixel_shape, capacity, device, rng):
        import torch
        from torch import nn

        from harness.nets import mlp

        super().__init__(cfg, motor_dim, pixel_shape, capacity, device, rng, split_heads=True)
        self.scale = SUGARL_REWARD_SCALE.get(cfg.task, 1.0) if cfg.reward_scale is None else cfg.reward_scale
        self.inverse = nn.Sequential(mlp(2 * self.encoder.out_dim, cfg.inverse_hidden, 2, motor_dim, act=nn.ReLU),
                                     nn.Tanh()).to(device)
        self.inverse_opt = torch.optim.Adam(self.inverse.parameters(), lr=cfg.inverse_lr)

    def seed_sensory_action(self) -> np.ndarray:
        """SUGARL seeds its fovea with uniform actions (its act() before learning_starts); the camera stays still."""
        if self.cfg.sensory_kind == "fovea":
            return self.rng.uniform(-1, 1, self.sensor_dim).astype(np.float32)
        return super().seed_sensory_action()

    def update(self, batch: dict, obs_views: list, next_views: list) -> dict[str, float]:
        """The sensorimotor reward under the current inverse model, then its own step, then SAC's."""
        torch = self._torch
        with torch.no_grad():
            z = torch.cat([self.sac.features(obs_views[0]), self.sac.features(next_views[0])], -1)
        motor = batch["action"][:, : self.motor_dim]
        weight = batch["weight"]  # 0 where the row starts an episode: no transition to invert
        with torch.enable_grad():
            predicted = self.inverse(z)
            per_row = (predicted - motor).pow(2).mean(-1)
            inverse_loss = (weight * per_row).sum() / weight.sum().clamp(min=1.0)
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


def build_sugarl(ctx):
    """The paper's SUGARL (sensory_kind='fovea') or sugarl_camera (sensory_kind='camera')."""
    cfg, pixel_shape = ctx.cfg, ctx.pixel_shape
    if (cfg.sensory_kind == "fovea") != (tuple(pixel_shape) == fovea_pixel_shape(cfg.fovea)):
        raise ValueError(f"sensory_kind={cfg.sensory_kind!r} does not match the env's frames {pixel_shape}: "
                         "--method sugarl trains on the fovea, --method sugarl_camera moves the camera")
    return SugarlAgent(cfg, ctx.motor_dim, pixel_shape, ctx.capacity, ctx.device, ctx.rng)


def _fovea(preset: dict[str, Any]) -> dict[str, Any]:
    """A SUGARL preset on the fovea: one frame per row (the env stacks), no sensory period."""
    return {**preset, "sensory_kind": "fovea", "frame_stack": 1, "sensor_phase": False}


SUGARL_CAMERA_PRESETS: dict[str, dict[str, Any]] = {name: {**p, "sensory_kind": "camera"} for name, p in MF_JOINT_PRESETS.items()}
SUGARL_CAMERA_PRESETS["small"] = {**SUGARL_CAMERA_PRESETS["small"], "inverse_hidden": 256}
SUGARL_CAMERA_PRESETS["smoke"] = {**SUGARL_CAMERA_PRESETS["smoke"], "inverse_hidden": 32}
SUGARL_PRESETS: dict[str, dict[str, Any]] = {name: _fovea(p) for name, p in SUGARL_CAMERA_PRESETS.items()}
# smoke renders a smaller frame (the same geometry scaled: fovea 30 of 48) so CI stays fast.
SUGARL_PRESETS["smoke"] = {**SUGARL_PRESETS["smoke"], "fovea": {"obs_size": 48, "size": 30}}
