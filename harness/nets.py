"""Shared network blocks: the conv encoder and decoder of the world model (release models.py
layout, §4.1) and plain MLPs. MOSER and the model-based baselines import these; nothing here
knows about cameras.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from harness.precision import upcast


def mlp(inp: int, hidden: int, layers: int, out: int, act: type[nn.Module] = nn.ELU) -> nn.Sequential:
    """`layers` hidden layers of width `hidden` with activation `act`, then a linear output."""
    mods: list[nn.Module] = []
    width = inp
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), act()]
        width = hidden
    mods.append(nn.Linear(width, out))
    return nn.Sequential(*mods)


def preprocess(pixels: torch.Tensor) -> torch.Tensor:
    """uint8 pixels -> float in [-0.5, 0.5] (release utils.py)."""
    return pixels.float() / 255.0 - 0.5


class ConvEncoder(nn.Module):
    """Four stride-2 kernel-4 convolutions: 64 -> 31 -> 14 -> 6 -> 2, channels depth x (1,2,4,8).

    With depth 32 the flattened output is 1024, the paper's embedding size; other depths get a
    linear projection to `embed`.
    """

    CHANNELS_LAST_MIN_IMAGES = 32

    def __init__(self, in_channels: int = 3, depth: int = 32, embed: int = 1024, image_size: int = 64,
                 channels_last: bool = True):
        super().__init__()
        self.channels_last = channels_last
        """Run the convolutions in channels-last memory format on batches of at least
        CHANNELS_LAST_MIN_IMAGES images (same values; on these CPUs 1.4x faster forward + backward
        on training batches, but slower on the few images of acting)."""
        chans = [in_channels, depth, 2 * depth, 4 * depth, 8 * depth]
        convs: list[nn.Module] = []
        for a, b in zip(chans[:-1], chans[1:]):
            convs += [nn.Conv2d(a, b, 4, stride=2), nn.ReLU()]
        self.convs = nn.Sequential(*convs, nn.Flatten())
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, in_channels, image_size, image_size)).shape[-1]
        self.proj = nn.Identity() if flat == embed else nn.Linear(flat, embed)
        self.embed = embed

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        """(..., C, H, W) uint8 or float in [-0.5, 0.5] -> (..., embed)."""
        x = preprocess(pixels) if pixels.dtype == torch.uint8 else pixels
        lead = x.shape[:-3]
        x = x.reshape(-1, *x.shape[-3:])
        if self.channels_last and x.shape[0] >= self.CHANNELS_LAST_MIN_IMAGES:
            x = x.contiguous(memory_format=torch.channels_last)
        y = self.proj(self.convs(x))
        return y.reshape(*lead, self.embed)


class ConvDecoder(nn.Module):
    """Linear -> (32*depth, 1, 1) -> transposed convs k(5,5,6,6) stride 2: 1 -> 5 -> 13 -> 30 -> 64.

    Returns the mean of a unit-variance Gaussian over pixels in the preprocessed scale.
    """

    def __init__(self, inp: int, out_channels: int = 3, depth: int = 32, channels_last: bool = True):
        super().__init__()
        self.depth = depth
        self.channels_last = channels_last
        """Run the transposed convolutions in channels-last memory format (same values; faster on
        these CPUs at every batch size measured, 1 to 2500 frames)."""
        self.fc = nn.Linear(inp, 32 * depth)
        self.deconvs = nn.Sequential(
            nn.ConvTranspose2d(32 * depth, 4 * depth, 5, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(4 * depth, 2 * depth, 5, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(2 * depth, depth, 6, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(depth, out_channels, 6, stride=2),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., inp) -> (..., C, 64, 64) pixel means."""
        lead = x.shape[:-1]
        h = self.fc(x.reshape(-1, x.shape[-1]))
        # The first transposed convolution sees a 1x1 input, so it is one matrix product with the
        # same weight and bias (several times faster than the convolution kernel on CPU).
        first = self.deconvs[0]
        k = first.weight.shape[-1]
        h = F.linear(h, first.weight.flatten(1).t(), first.bias.repeat_interleave(k * k))
        h = h.reshape(-1, first.out_channels, k, k)
        if self.channels_last:
            h = h.contiguous(memory_format=torch.channels_last)
        y = self.deconvs[1:](h)
        return y.reshape(*lead, *y.shape[1:])


LOG_2PI = 1.8378770664093453


def gaussian_image_log_prob(mean: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """log N(target; mean, 1) summed over (C, H, W), constant included (release decoder dist)."""
    sq = (target - upcast(mean)).pow(2).flatten(-3).sum(-1)  # fp32 even under autocast
    return -0.5 * sq - 0.5 * LOG_2PI * mean.shape[-3:].numel()
