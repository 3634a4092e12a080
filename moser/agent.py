"""The MOSER agent (§4, appendix Algorithm 1): VWM + motor actor-critic + sensory SAC.

It implements the small interface the one trainer drives (harness/trainer.py): begin_episode,
act, observe, end_episode, train, checkpoint/restore. Each sensory block (k agent steps under
one sensory action) is closed into one sensory transition (c, a^s, r^s, c', done) whose reward
comes from moser/intrinsic.py, and the sensory SAC is updated online, as in the release.
"""
from __future__ import annotations

from collections import defaultdict

import numpy as np
import torch

from moser.config import MoserConfig
from moser.intrinsic import SensoryBlock, block_reward
from harness.malloc import keep_freed_memory
from moser.motor import MotorActorCritic
from harness.precision import describe as describe_precision
from harness.precision import resolve_precision
from harness.replay import SequenceReplay
from moser.rssm import flatten_time
from moser.sensory_sac import SensorySAC
from moser.world_model import WorldModel

MODES = ("seed", "train", "eval")
MODEL_METRICS = ("model_loss", "kl", "obs_loss", "reward_loss", "prior_entropy", "post_entropy", "model_grad_norm",
                 "actor_loss", "critic_loss", "imag_return", "actor_grad_norm", "imag_reward")
"""train.csv columns of the world model's and the motor actor-critic's updates (WorldModel.train_step,
MotorActorCritic.train_step), averaged over an episode's updates."""
SENSORY_METRICS = ("sensor_reward", "r_amim", "r_nfp", "r_frm", "r_env", "sensor_out_of_bounds", "sensor_alpha",
                   "sensor_critic_loss", "sensor_actor_loss", "sensor_entropy", "sensor_alpha_loss", "sensor_batch_reward")
"""train.csv columns of the sensory policy: r^s and its raw terms (r_env for MB-free), and the sensory
SAC's update scalars (harness/sac.py, prefixed sensor_); episode means."""


class MoserAgent:
    """Acting, learning and checkpointing for one MOSER run."""

    metrics: tuple[str, ...] = MODEL_METRICS + SENSORY_METRICS
    """train.csv columns this agent reports beyond the trainer's own (harness/trainer.py); without an
    active camera (DreamerV2, MB-multiview) the instance's are MODEL_METRICS only."""

    def __init__(self, cfg: MoserConfig, motor_dim: int, pixel_shape: tuple[int, int, int], capacity: int,
                 device: torch.device, rng: np.random.Generator, active_camera: bool = True):
        self.cfg, self.motor_dim, self.device, self.rng = cfg, motor_dim, device, rng
        self.active_camera = active_camera
        self.autocast_dtype = resolve_precision(cfg.precision, device)  # the updates' arithmetic (None: fp32)
        print(f"[precision] world-model and motor updates in {describe_precision(cfg.precision, device)}", flush=True)
        self.wm = WorldModel(cfg.model, motor_dim, pixel_shape[0], pixel_shape[-1], self.autocast_dtype).to(device)
        self.motor = MotorActorCritic(self.wm.rssm.feat_size, motor_dim, cfg.motor, self.autocast_dtype).to(device)
        self.sensory = SensorySAC(cfg.sensory, device=device) if active_camera else None
        if self.sensory is None:  # no sensory policy: no sensory columns in train.csv
            self.metrics = MODEL_METRICS
        self.replay = SequenceReplay(capacity, pixel_shape, motor_dim)
        if device.type == "cpu":
            keep_freed_memory()  # after the replay's allocation: harness/malloc.py
        self.updates = 0
        self._episode_stats: dict[str, list[float]] = defaultdict(list)
        self._state = None
        self._block: SensoryBlock | None = None
        self._held = np.zeros(3, np.float32)
        self._view_condition = np.zeros(3, np.float32)
        # Evaluation draws its posterior and motor-mode samples from its own generator, so the
        # training stream never depends on how (or how often) the agent was evaluated.
        self._eval_generator = torch.Generator(device=device)

    # ----- acting -----------------------------------------------------------------------------
    def _condition(self, obs: dict) -> np.ndarray:
        """The decoder's view condition for a frame: the view change in effect, or the pose.

        The view change is the sensory action as the env applied it (info['sensor_delta'], in
        action units): the chosen a^s, except after an out-of-bounds reset or clip, where the
        rendered view came from another change than the one asked for.
        """
        if self.cfg.model.condition == "pose":
            return np.asarray(obs["camera"], np.float32)
        return self._view_condition.copy()

    def begin_evaluation(self, seed: int) -> None:
        """Seed the evaluation generator (the trainer calls this before each evaluation episode)."""
        self._eval_generator.manual_seed(int(seed))

    @torch.no_grad()
    def _filter(self, obs: dict, motor_action: np.ndarray, is_first: bool, training: bool):
        pixels = torch.as_tensor(obs["pixels"], device=self.device).unsqueeze(0)
        embed = self.wm.encoder(pixels)
        action = torch.as_tensor(motor_action, device=self.device, dtype=torch.float32).unsqueeze(0)
        first = torch.tensor([float(is_first)], device=self.device)
        state = self._state if self._state is not None else self.wm.rssm.initial(1, self.device)
        post, prior = self.wm.rssm.obs_step(state, action, embed, first, generator=None if training else self._eval_generator)
        self._state = post
        return post, prior, pixels

    def begin_episode(self, obs: dict, training: bool) -> None:
        """Reset the latent filter on the first frame (camera at the start pose, a^s = 0)."""
        self._state, self._block = None, None
        self._held = np.zeros(3, np.float32)
        self._view_condition = np.zeros(3, np.float32)
        self._filter(obs, np.zeros(self.motor_dim, np.float32), True, training)
        if training:
            self.replay.add(obs["pixels"], np.zeros(self.motor_dim, np.float32), 0.0, True, self._condition(obs), obs["camera"])

    @torch.no_grad()
    def act(self, obs: dict, sensor_due: bool, mode: str) -> np.ndarray:
        """Motor action (plus the sensory action when the env is about to apply one)."""
        if mode == "seed":
            motor = self.rng.uniform(-1, 1, self.motor_dim).astype(np.float32)
        else:
            feat = self.wm.rssm.feat(self._state)
            motor = self.motor.actor(feat, deterministic=(mode == "eval"), generator=self._eval_generator).squeeze(0)
            if mode == "train":
                motor = (motor + self.cfg.motor.explore_noise * torch.randn_like(motor)).clamp(-1, 1)
            motor = motor.cpu().numpy().astype(np.float32)
        if not self.active_camera:
            return motor
        if sensor_due and mode != "seed":
            if mode == "train":
                self._close_block(obs["camera"])
            self._held = self.sensory.act(obs["camera"], deterministic=(mode == "eval"))
            if mode == "train":
                self._block = SensoryBlock(list(map(float, obs["camera"])), list(map(float, self._held)))
        return np.concatenate([motor, self._held if mode != "seed" else np.zeros(3, np.float32)]).astype(np.float32)

    def observe(self, obs: dict, action: np.ndarray, reward: float, info: dict, training: bool) -> None:
        """Filter the new frame; in training, store it and add it to the open sensory block."""
        motor = action[: self.motor_dim]
        post, prior, pixels = self._filter(obs, motor, False, training)
        if not training:
            return
        if info.get("sensor_applied"):
            self._view_condition = np.asarray(info.get("sensor_delta", action[self.motor_dim:]), np.float32)
        condition = self._condition(obs)
        self.replay.add(obs["pixels"], motor, reward, False, condition, obs["camera"])
        block = self._block
        if block is not None:
            if info.get("sensor_applied"):
                # Out of bounds: with 'reset' the env puts the camera back at the start pose and
                # reports a sensory terminal, which only ends the SAC episode if configured.
                block.out_of_bounds = bool(info.get("sensor_out_of_bounds", False))
                block.terminal = self.cfg.sensory.terminal_on_reset and bool(info.get("sensor_terminal", False))
            cond = torch.as_tensor(condition, device=self.device).unsqueeze(0) if self.wm.cond_dim else None
            block.add_frame(post["logits"], prior["logits"], self.wm.rssm.feat(post), cond, pixels, reward)

    def _close_block(self, camera_after) -> None:
        """Turn the open block into a sensory transition and update the sensory SAC."""
        block, self._block = self._block, None
        if block is None or len(block) == 0:
            return
        reward, terms = block_reward(self.wm, block, self.cfg.intrinsic)
        scalars = self.sensory.observe(np.asarray(block.camera_before, np.float32), np.asarray(block.sensor_action, np.float32),
                                       reward, np.asarray(camera_after, np.float32), block.terminal, self.rng)
        stats = self._episode_stats
        stats["sensor_reward"].append(reward)
        stats["sensor_out_of_bounds"].append(float(block.out_of_bounds))
        for key, value in {**terms, **scalars}.items():
            stats[key if key.startswith("sensor_") else f"r_{key}"].append(value)

    def end_episode(self, obs: dict, training: bool) -> dict[str, float]:
        """Close the last block; return the episode's sensory statistics (means)."""
        if training and self.active_camera:
            self._close_block(obs["camera"])
        stats = {k: float(np.mean(v)) for k, v in self._episode_stats.items() if v}
        if self.sensory is not None:
            stats["sensor_alpha"] = self.sensory.alpha
        self._episode_stats = defaultdict(list)
        return stats

    # ----- learning ---------------------------------------------------------------------------
    def train(self, updates: int) -> dict[str, float]:
        """`updates` steps of world model, then motor actor and critic, each on a fresh batch."""
        sums: dict[str, float] = defaultdict(float)
        if self._block is not None:
            self._block.settle(self.wm, self.cfg.intrinsic)  # score its frames with the model that filtered them
        for _ in range(updates):
            batch = self.replay.sample(self.cfg.batch, self.cfg.seq_len, self.rng, self.device)
            scalars, post = self.wm.train_step(batch)
            scalars.update(self.motor.train_step(self.wm.rssm, self.wm.reward_head, flatten_time(post)))
            for k, v in scalars.items():
                sums[k] += v
            self.updates += 1
        return {k: v / max(1, updates) for k, v in sums.items()}

    # ----- checkpointing ----------------------------------------------------------------------
    def checkpoint(self) -> dict:
        """Everything but the sequence replay's rows (those are flushed as chunks)."""
        state = {"wm": self.wm.state_dict(), "wm_opt": self.wm.optimizer.state_dict(), "motor": self.motor.checkpoint(),
                 "updates": self.updates, "replay_rows": self.replay.total}
        if self.sensory is not None:
            state["sensory"] = self.sensory.checkpoint()
        return state

    def restore(self, state: dict) -> None:
        self.wm.load_state_dict(state["wm"])
        self.wm.optimizer.load_state_dict(state["wm_opt"])
        self.motor.restore(state["motor"])
        self.updates = state["updates"]
        if self.sensory is not None:
            self.sensory.restore(state["sensory"])
