"""The view-conditional world model (VWM, §4.1, Eq. 1).

Encoder + RSSM + an image decoder that sees [latent, view condition] + a reward head. The view
condition is the sensory action a^s in effect when the frame was rendered (Eq. 1), the
normalised camera pose, or nothing (the 'w/o VWM' ablation). With condition 'none' and no
sensory action this is the DreamerV2-style model the MB baselines reuse.
"""
from __future__ import annotations

import torch
from torch import nn

from harness.replay import Batch
from moser.config import ModelConfig
from harness.nets import ConvDecoder, ConvEncoder, gaussian_image_log_prob, mlp, preprocess
from harness.precision import autocast, upcast
from moser.rssm import RSSM, State, balanced_kl, categorical_entropy
from harness.timing import section

CONDITION_DIM = {"action": 3, "pose": 3, "none": 0}


class WorldModel(nn.Module):
    """VWM: q(s_t|s_{t-1},a_{t-1},o_t), p(s_t|s_{t-1},a_{t-1}), p(o_t|s_t,a^s), p(r_t|s_t)."""

    def __init__(self, cfg: ModelConfig, action_dim: int, image_channels: int = 3, image_size: int = 64,
                 autocast_dtype: torch.dtype | None = None):
        super().__init__()
        self.cfg = cfg
        self.autocast_dtype = autocast_dtype
        """torch.bfloat16: train_step's forward runs under autocast (harness/precision.py); None: fp32."""
        self.cond_dim = CONDITION_DIM[cfg.condition]
        self.encoder = ConvEncoder(image_channels, cfg.cnn_depth, cfg.embed, image_size)
        self.rssm = RSSM(action_dim, cfg.embed, cfg.deter, cfg.hidden, cfg.stoch, cfg.classes)
        feat = self.rssm.feat_size
        self.decoder = ConvDecoder(feat + self.cond_dim, image_channels, cfg.cnn_depth)
        self.reward_head = mlp(feat, cfg.reward_units, 2, 1)
        self.optimizer = torch.optim.Adam(self.parameters(), lr=cfg.lr)

    def decode(self, feat: torch.Tensor, condition: torch.Tensor | None) -> torch.Tensor:
        """Pixel means of p(o | s, view condition)."""
        if self.cond_dim:
            feat = torch.cat([feat, condition], -1)
        return self.decoder(feat)

    def predict_reward(self, feat: torch.Tensor) -> torch.Tensor:
        """Mean of p(r | s)."""
        return upcast(self.reward_head(feat).squeeze(-1))

    def image_log_prob(self, feat: torch.Tensor, condition: torch.Tensor | None, pixels: torch.Tensor) -> torch.Tensor:
        """log p(o | s, condition), summed over pixels with the Gaussian constant (nats).

        `pixels`: uint8 frames, or frames already preprocessed (ConvEncoder.images)."""
        target = preprocess(pixels) if pixels.dtype == torch.uint8 else pixels
        return gaussian_image_log_prob(self.decode(feat, condition), target)

    def loss(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float], State]:
        """Negative ELBO of Eq. 1 on a batch; returns the loss, scalars and the posteriors."""
        images = self.encoder.images(batch.pixels)  # preprocessed once: the encoder's input and the decoder's target
        embed = self.encoder(images)
        post, prior = self.rssm.observe(embed, batch.action, batch.is_first)
        feat = self.rssm.feat(post)
        obs_ll = self.image_log_prob(feat, batch.condition, images)
        obs_loss = -obs_ll.mean()
        # The reward of a true episode start belongs to no transition: mask it out (and only it).
        valid = batch.reward_weights()
        reward_err = (self.predict_reward(feat) - batch.reward).pow(2)
        reward_loss = 0.5 * (reward_err * valid).sum() / valid.sum().clamp(min=1.0)
        kl = balanced_kl(post["logits"], prior["logits"], self.cfg.kl_balance, self.cfg.free_nats)
        total = self.cfg.kl_scale * kl + obs_loss + reward_loss
        with torch.no_grad():
            prior_ent = categorical_entropy(prior["logits"]).mean().item()
            post_ent = categorical_entropy(post["logits"]).mean().item()
        scalars = {"model_loss": total.item(), "kl": kl.item(), "obs_loss": obs_loss.item(),
                   "reward_loss": reward_loss.item(), "prior_entropy": prior_ent, "post_entropy": post_ent}
        return total, scalars, post

    def train_step(self, batch: Batch) -> tuple[dict[str, float], State]:
        """One Adam step on Eq. 1 with gradient clipping; returns scalars and detached posteriors."""
        with section("wm.forward"), autocast(batch.pixels.device, self.autocast_dtype):
            total, scalars, post = self.loss(batch)
        if not torch.isfinite(total):
            raise FloatingPointError(f"world-model loss is {total.item()} (kl {scalars['kl']}, obs {scalars['obs_loss']})")
        with section("wm.backward"):
            self.optimizer.zero_grad(set_to_none=True)
            total.backward()
        with section("wm.step"):
            scalars["model_grad_norm"] = nn.utils.clip_grad_norm_(self.parameters(), self.cfg.grad_clip).item()
            self.optimizer.step()
        return scalars, {k: v.detach() for k, v in post.items()}
