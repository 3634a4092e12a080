"""The sensory policy: SAC (harness/sac.py) on the normalised camera state c (§4.2, appendix Algorithm 2).

One component, fed different rewards: MOSER's intrinsic rewards, the environment reward
(MB-free), or a baseline's own. It owns a small replay of sensory transitions
(c, a^s, r^s, c', done), one per sensory block, and updates online as the release does.
"""
from __future__ import annotations

import numpy as np
import torch

from moser.config import SensoryConfig
from harness.sac import SAC, SquashedGaussianActor  # noqa: F401  (SquashedGaussianActor: re-exported)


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


class SensorySAC(SAC):
    """The sensory policy: SAC on the normalised camera state c with its own replay (one row per block)."""

    def __init__(self, cfg: SensoryConfig, obs_dim: int = 3, action_dim: int = 3, device: str | torch.device = "cpu"):
        super().__init__(obs_dim, action_dim, cfg, device=device)
        self.replay = SensoryReplay(obs_dim, action_dim)
        self.baseline: float | None = None
        """Running mean of r^s (cfg.reward_baseline > 0); None before the first block."""

    @torch.no_grad()
    def act(self, camera_state: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """a^s for one normalised camera state: a sample while training, tanh(mean) in evaluation."""
        obs = torch.as_tensor(np.asarray(camera_state, np.float32), device=self.device).unsqueeze(0)
        return super().act(obs, deterministic).squeeze(0).cpu().numpy().astype(np.float32)

    def update(self, batch_np: dict[str, np.ndarray]) -> dict[str, float]:
        """One SAC step (critics, actor, temperature, Polyak targets) on a numpy minibatch."""
        batch = {k: torch.as_tensor(v, device=self.device) for k, v in batch_np.items()}
        return {f"sensor_{k}": v for k, v in super().update(batch).items()}

    def observe(self, obs, action, reward: float, next_obs, done: bool, rng: np.random.Generator) -> dict[str, float]:
        """Store a sensory transition and, once the replay holds a batch, update (release schedule).

        With cfg.reward_baseline = rate > 0 the stored reward is r - b, where b is the running mean
        of the earlier blocks' r (b starts at the first r), then b += rate * (r - b)."""
        rate = self.cfg.reward_baseline
        if rate > 0:
            if self.baseline is None:
                self.baseline = float(reward)
            centred = float(reward) - self.baseline
            self.baseline += rate * (float(reward) - self.baseline)
            reward = centred
        self.replay.add(obs, action, reward, next_obs, done)
        scalars: dict[str, float] = {}
        if self.replay.size >= self.cfg.batch:
            for _ in range(self.cfg.updates_per_block):
                scalars = self.update(self.replay.sample(self.cfg.batch, rng))
        return scalars

    def checkpoint(self) -> dict:
        """Networks, optimisers and replay."""
        return {**super().checkpoint(), "replay": self.replay.state_dict(), "baseline": self.baseline}

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.replay.load_state_dict(state["replay"])
        self.baseline = state.get("baseline")
