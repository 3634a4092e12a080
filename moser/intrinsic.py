"""The three intrinsic rewards of the sensory policy (§4.2, Eq. 4-6).

They are computed per sensory block: the k frames rendered under one sensory action a^s (the
frames returned by the step that applied a^s and the k-1 steps after it), so every frame is
paired with the view that produced it. The release pairs the block's first frame with the
previous view (moser-release-facts §4); we do not.

Every frame is scored by the model that filtered it: a block still open when the world model is
about to train is settled first (its frames so far are scored and only their sums kept), so NFP
and FRM never judge a frame's stored features with a decoder or reward head trained after them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch

from moser.config import IntrinsicConfig
from moser.rssm import categorical_entropy


def amim_reward(post_logits: torch.Tensor, prior_logits: torch.Tensor, form: str) -> torch.Tensor:
    """AMIM averaged over the block's frames, in nats; inputs are (k, S, K) logits.

    form='info_gain' (the default of IntrinsicConfig): H(prior) - H(posterior), the release's
    (MOSER.py:506-511), i.e. Eq. 3 without dropping its first term. form='posterior_entropy':
    Eq. 4 as printed, -H(s_{t+1} | s_t, a_t, o_{t+1}).
    """
    post_h = categorical_entropy(post_logits).mean()
    if form == "posterior_entropy":
        return -post_h
    if form == "info_gain":
        return categorical_entropy(prior_logits).mean() - post_h
    raise ValueError(f"unknown AMIM form {form!r}; valid: posterior_entropy, info_gain")


def nfp_reward(world_model, feat: torch.Tensor, condition: torch.Tensor | None, pixels: torch.Tensor) -> torch.Tensor:
    """NFP (Eq. 5): log p(o_{t+1} | s_{t+1}, a^s_t) under the decoder, averaged over the block (nats)."""
    return world_model.image_log_prob(feat, condition, pixels).mean()


def frm_reward(world_model, feat: torch.Tensor) -> torch.Tensor:
    """FRM (Eq. 6): the reward head's prediction for the block's latent states, averaged."""
    return world_model.predict_reward(feat).mean()


@dataclass
class SensoryBlock:
    """Everything one sensory block collects while its k frames arrive."""

    camera_before: list[float]
    """Normalised camera state c_t the sensory action was chosen from."""
    sensor_action: list[float]
    out_of_bounds: bool = False
    terminal: bool = False
    """Whether the block ends the sensory episode (no bootstrap in the SAC target)."""
    post_logits: list[torch.Tensor] = field(default_factory=list)
    prior_logits: list[torch.Tensor] = field(default_factory=list)
    feats: list[torch.Tensor] = field(default_factory=list)
    conditions: list[torch.Tensor] = field(default_factory=list)
    pixels: list[torch.Tensor] = field(default_factory=list)
    env_reward: float = 0.0
    scored_sums: dict[str, float] = field(default_factory=dict)
    """Sums over the frames already scored (by `settle`) of each raw term."""
    scored: int = 0
    """How many frames `scored_sums` covers; their tensors have been dropped."""

    def add_frame(self, post_logits, prior_logits, feat, condition, pixels, reward: float) -> None:
        """Record one frame rendered under this block's view."""
        self.post_logits.append(post_logits)
        self.prior_logits.append(prior_logits)
        self.feats.append(feat)
        self.conditions.append(condition)
        self.pixels.append(pixels)
        self.env_reward += reward

    def __len__(self) -> int:
        return self.scored + len(self.feats)

    @torch.no_grad()
    def pending_sums(self, world_model, cfg: IntrinsicConfig) -> dict[str, float]:
        """Sums over the not yet scored frames of each raw term, under the current model.

        A term whose weight is 0 is not computed (the ablations).
        """
        n = len(self.feats)
        sums: dict[str, float] = {}
        if n == 0 or cfg.source == "env":
            return sums
        feat = torch.cat(self.feats)
        if cfg.amim:
            sums["amim"] = n * amim_reward(torch.cat(self.post_logits), torch.cat(self.prior_logits), cfg.amim_form).item()
        if cfg.nfp:
            cond = torch.cat(self.conditions) if self.conditions[0] is not None else None
            sums["nfp"] = n * nfp_reward(world_model, feat, cond, torch.cat(self.pixels)).item()
        if cfg.frm:
            sums["frm"] = n * frm_reward(world_model, feat).item()
        return sums

    def settle(self, world_model, cfg: IntrinsicConfig) -> None:
        """Score the frames received so far with the current model, keep only their sums.

        The agent calls this before the world model trains while the block is open.
        """
        for key, value in self.pending_sums(world_model, cfg).items():
            self.scored_sums[key] = self.scored_sums.get(key, 0.0) + value
        self.scored += len(self.feats)
        for frames in (self.post_logits, self.prior_logits, self.feats, self.conditions, self.pixels):
            frames.clear()


def block_reward(world_model, block: SensoryBlock, cfg: IntrinsicConfig) -> tuple[float, dict[str, float]]:
    """r^s = a1*AMIM + a2*NFP + a3*FRM for a finished block (or the env reward, for MB-free).

    Each raw term is the mean over the block's frames; frames settled earlier keep the scores
    they got then. The block is not changed. Returns (r^s, the raw terms).
    """
    if len(block) == 0:
        return 0.0, {}
    if cfg.source == "env":
        terms = {"env": block.env_reward / len(block)}
        return terms["env"], terms
    sums = dict(block.scored_sums)
    for key, value in block.pending_sums(world_model, cfg).items():
        sums[key] = sums.get(key, 0.0) + value
    terms = {key: total / len(block) for key, total in sums.items()}
    reward = cfg.amim * terms.get("amim", 0.0) + cfg.nfp * terms.get("nfp", 0.0) + cfg.frm * terms.get("frm", 0.0)
    return reward, terms
