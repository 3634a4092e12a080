"""SUGARL (Shang & Ryoo, NeurIPS 2023), the §5.1 baseline, and this project's camera adaptation.

`sugarl`: the paper's SUGARL, as elicassion/sugarl agent/drqv2_dmc_sugarl.py builds it. The camera
stays fixed; the sensory action moves a fovea over the fixed frame (harness/envs/fovea.py: 84 x 84
grey, fovea 50 px, relative shifts, 3-frame stack, 3-stack max PVM).
`sugarl_camera`: this project's own adaptation, not in the paper: the same agent whose sensory
action moves MOSER's camera (distance, azimuth, elevation deltas every k steps), with the camera
state and the sensory phase appended to every trunk's output (baselines/drq.py PixelConfig.sensor_phase).

Both are DrQ-v2 (baselines/drqv2.py) with SUGARL's parts:
    heads          motor and sensory heads on the actor's trunk (ActiveActor); per-part twin critic
                   heads on the critic's trunk, Q = Q_m(h, a^m) + Q_s(h, a^s) (ActiveCritic)
    inverse model  its own trunk Linear(2 x conv maps -> 2 x feature_dim) + LayerNorm + tanh on the
                   encoder's conv maps of s (detached) and of s_{t+1}, then a ReLU MLP to tanh(a^m);
                   trained by its MSE alone (SelfPredictionNetwork, update_sfn), Adam, torch's init
    r_sm           -||a^m_hat - a^m||^2 / |A^m| of the prediction before the model's step, scaled per
                   task (common/utils.py get_sugarl_reward_scale_dmc) and added to the TD target:
                   r_sm_mode=batch_mean (the released code: the batch's mean, the same for every
                   transition) or per_transition (the paper's equation)
    TD target      td_target=release (common/buffer.py NstepRewardDoubleActionReplayBuffer: the 3-step
                   return bootstrapped from s_{t+1} with gamma^(n-1)) or nstep (DrQ-v2's, from s_{t+n})
docs/baselines.md lists every setting against its file and line.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.drqv2 import DRQV2_PRESETS, DrqV2Agent, DrqV2Config, trunk, weighted_mean
from harness.envs.fovea import FoveaSettings, check_fovea, fovea_pixel_shape

# SUGARL's per-task reward scales (common/utils.py get_sugarl_reward_scale_dmc: a reference return
# / 500 per task); its default branch returns 1.0 for every task it does not list (quadruped, Jaco).
SUGARL_REWARD_SCALE = {"walker_walk": 290 / 500, "cheetah_run": 245 / 500, "reacher_easy": 200 / 500}
SENSORY_KINDS = ("fovea", "camera")
R_SM_MODES = ("batch_mean", "per_transition")
TD_TARGETS = ("release", "nstep")


@dataclass(frozen=True)
class SugarlConfig(DrqV2Config):
    """A SUGARL run: DrQ-v2 with SUGARL's DMC settings, per-part heads and the sensorimotor reward."""

    batch: int | None = 256
    """--batch-size 256 (SUGARL's, every task)."""
    nstep: int | None = 3
    """--n-step-reward 3."""
    std_schedule: tuple[float, float, float] | None = (1.0, 0.1, 50_000.0)
    """--stddev-schedule linear(1.0,0.1,50000), in agent steps (global_transitions)."""
    sensory_kind: str = "fovea"
    """'fovea' (the paper's SUGARL: a crop of the fixed view) or 'camera' (sugarl_camera: moves the camera)."""
    fovea: FoveaSettings = field(default_factory=FoveaSettings)
    """The fovea variant's settings (harness/envs/fovea.py); used when sensory_kind='fovea'."""
    reward_scale: float | None = None
    """Weight of the sensorimotor reward; None takes SUGARL's per-task scale (1.0 for tasks it lacks)."""
    inverse_hidden: int = 1024
    """Width of the inverse model's two hidden layers (--hidden-dim)."""
    inverse_lr: float = 1e-4
    """Adam learning rate of the inverse model (--lr)."""
    r_sm_mode: str = "batch_mean"
    """How r_sm enters the TD target: 'batch_mean' (the released code's (B,1) + (B,) broadcast: r_i +
    scale * mean_j r_sm_j, what produced the published numbers) or 'per_transition' (r_i + scale * r_sm_i,
    the paper's equation)."""
    td_target: str = "release"
    """'release' (the released buffer: R_t^(n) + gamma^(n-1) V(s_{t+1})) or 'nstep' (DrQ-v2's:
    R_t^(n) + gamma^n V(s_{t+n})); the inverse model sees (s_t, s_{t+1}) in both."""

    def sensory_dim(self) -> int:
        return 2 if self.sensory_kind == "fovea" else 3

    def sees_camera(self) -> bool:
        return self.sensory_kind == "camera"

    def env_options(self, variant: str) -> dict[str, Any]:
        return {"fovea": self.fovea} if variant == "fovea" else {}

    def check(self) -> None:
        for name, valid in (("sensory_kind", SENSORY_KINDS), ("r_sm_mode", R_SM_MODES), ("td_target", TD_TARGETS)):
            if getattr(self, name) not in valid:
                raise ValueError(f"{name}={getattr(self, name)!r} is not one of {', '.join(valid)}")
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


def make_inverse_model(repr_dim: int, state_dim: int, motor_dim: int, feature_dim: int, hidden: int):
    """SUGARL's SelfPredictionNetwork: a^m_hat = tanh(MLP(trunk([conv maps of s; of s']))); the
    trunk is Linear(2 repr_dim, 2 feature_dim) + LayerNorm + tanh, the MLP two ReLU layers of
    `hidden`. sugarl_camera appends the states of s and s' to the trunk's output. Torch's default init."""
    import torch
    from torch import nn

    from harness.nets import mlp

    class InverseModel(nn.Module):
        def __init__(self):
            super().__init__()
            self.trunk = trunk(2 * repr_dim, 2 * feature_dim)
            self.pred_net = mlp(2 * feature_dim + 2 * state_dim, hidden, 2, motor_dim, act=nn.ReLU)

        def forward(self, rep, next_rep, state=None, next_state=None):
            h = self.trunk(torch.cat([rep, next_rep], -1))
            if state is not None:
                h = torch.cat([h, state, next_state], -1)
            return torch.tanh(self.pred_net(h))

    return InverseModel()


class SugarlAgent(DrqV2Agent):
    """DrQ-v2 agent with SUGARL's per-part heads, inverse model and sensorimotor reward (fovea or camera)."""

    metrics = (*DrqV2Agent.metrics, "inverse_loss", "motor_action_var", "sugarl_reward")
    """Beyond DrQ-v2's: the inverse model's loss and the batch's motor-action variance (the loss of
    predicting the batch mean: an inverse model that learns nothing sits at it)."""
    NETS = (*DrqV2Agent.NETS, "inverse", "inverse_opt")

    def __init__(self, cfg: SugarlConfig, motor_dim, pixel_shape, capacity, device, rng):
        import torch

        super().__init__(cfg, motor_dim, pixel_shape, capacity, device, rng)
        self.scale = SUGARL_REWARD_SCALE.get(cfg.task, 1.0) if cfg.reward_scale is None else cfg.reward_scale
        self.inverse = make_inverse_model(self.encoder.repr_dim, self.state_dim, motor_dim, cfg.feature_dim,
                                          cfg.inverse_hidden).to(device)
        self.inverse_opt = torch.optim.Adam(self.inverse.parameters(), lr=cfg.inverse_lr)

    def seed_sensory_action(self) -> np.ndarray:
        """SUGARL seeds its fovea with uniform actions (its act() before learning_starts); the camera stays still."""
        if self.cfg.sensory_kind == "fovea":
            return self.rng.uniform(-1, 1, self.sensor_dim).astype(np.float32)
        return super().seed_sensory_action()

    def transitions(self) -> dict[str, Any]:
        """The release's target bootstraps from s_{t+1} with gamma^(n-1) (common/buffer.py); DrQ-v2's
        from s_{t+n}, with s_{t+1} beside it for the inverse model."""
        cfg = self.cfg
        if cfg.td_target == "nstep":
            return self.sample_transitions(self.batch, self.nstep, cfg.gamma, step_obs=self.nstep != 1)
        t = self.sample_transitions(self.batch, self.nstep, cfg.gamma, next_k=1)
        t["discount"] = np.full_like(t["discount"], cfg.gamma ** (self.nstep - 1))
        return t

    def inverse_step(self, rep, next_rep, motor, weight, state=None, next_state=None) -> tuple[Any, dict[str, float]]:
        """SUGARL's update_sfn: predict a^m from the conv maps (rep must come detached), take the inverse
        model's step on its weighted MSE, and return r_sm of the pre-step prediction with the scalars."""
        torch = self._torch
        with torch.enable_grad():
            predicted = self.inverse(rep, next_rep, state, next_state)
            loss = weighted_mean((predicted - motor).pow(2).mean(-1), weight)
            self.inverse_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.inverse_opt.step()
        r_sm = sugarl_reward(predicted.detach(), motor)
        mean = (weight[:, None] * motor).sum(0) / weight.sum().clamp(min=1.0)
        variance = weighted_mean((motor - mean).pow(2).mean(-1), weight)
        return r_sm, {"inverse_loss": loss.item(), "motor_action_var": variance.item(),
                      "sugarl_reward": weighted_mean(r_sm, weight).item()}

    def shaped_reward(self, batch: dict, rep, next_rep) -> tuple[Any, dict[str, float]]:
        """The return plus scale * r_sm: the batch's mean of r_sm (release) or each transition's own."""
        torch = self._torch
        if "step_obs" in batch:  # td_target=nstep: s' is s_{t+n}, the inverse model needs s_{t+1}
            with torch.no_grad():
                step_rep = self._run(self.encoder, batch["step_obs"])
            step_state = self.states(batch, "step_camera")
        else:
            step_rep, step_state = next_rep, self.states(batch, "next_camera")
        weight = batch["weight"]
        r_sm, scalars = self.inverse_step(rep.detach(), step_rep, batch["action"][:, : self.motor_dim], weight,
                                          self.states(batch, "camera"), step_state)
        bonus = weighted_mean(r_sm, weight) if self.cfg.r_sm_mode == "batch_mean" else r_sm
        return batch["reward"] + self.scale * bonus, scalars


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


# paper: SUGARL's DMC settings (its argparse and scripts/dmc_50.sh: buffer 100000, learning starts
# 2000 transitions = 4000 env steps) on DrQ-v2's paper preset; small and smoke are DrQ-v2's.
SUGARL_CAMERA_PRESETS: dict[str, dict[str, Any]] = {
    name: {**{k: v for k, v in p.items() if k not in ("batch", "nstep", "std_schedule", "image_size")},
           "sensory_kind": "camera", "sensor_phase": True}
    for name, p in DRQV2_PRESETS.items()}
SUGARL_CAMERA_PRESETS["paper"]["replay_capacity"] = 100_000
SUGARL_CAMERA_PRESETS["small"].update(batch=64, inverse_hidden=256)
SUGARL_CAMERA_PRESETS["smoke"].update(batch=8, inverse_hidden=32, std_schedule=(1.0, 0.1, 600.0))
SUGARL_PRESETS: dict[str, dict[str, Any]] = {name: _fovea(p) for name, p in SUGARL_CAMERA_PRESETS.items()}
# smoke renders a smaller frame (the same geometry scaled: fovea 30 of 48) so CI stays fast.
SUGARL_PRESETS["smoke"] = {**SUGARL_PRESETS["smoke"], "fovea": {"obs_size": 48, "size": 30}}
