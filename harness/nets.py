"""Shared network blocks: the conv encoder and decoder of the world model (release models.py
layout, §4.1) and plain MLPs. MOSER and the model-based baselines import these; nothing here
knows about cameras.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


class MLP(nn.Sequential):
    """nn.Sequential over the last axis, run on a 2-D view of its input: an in-place activation
    then acts on a matrix product's own output, where on a view of it autograd would add copies."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        y = super().forward(x.reshape(-1, x.shape[-1]))
        return y.reshape(*lead, y.shape[-1])


def mlp(inp: int, hidden: int, layers: int, out: int, act: type[nn.Module] = nn.ELU) -> MLP:
    """`layers` hidden layers of width `hidden` with activation `act`, then a linear output.

    ELUs run in place: the same values, and their backward reads the output (exp(x) = y + 1 for
    x < 0) instead of recomputing exp(x), about 3x faster.
    """
    mods: list[nn.Module] = []
    width = inp
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), act(inplace=True) if act is nn.ELU else act()]
        width = hidden
    mods.append(nn.Linear(width, out))
    return MLP(*mods)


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

    def images(self, pixels: torch.Tensor) -> torch.Tensor:
        """(..., C, H, W) uint8 -> the same shape preprocessed to float in [-0.5, 0.5], in the
        memory format the convolutions take (channels-last on batches of CHANNELS_LAST_MIN_IMAGES
        or more); float input is taken as preprocessed."""
        if self.channels_last and math.prod(pixels.shape[:-3]) >= self.CHANNELS_LAST_MIN_IMAGES:
            # uint8 before preprocess: a quarter of the bytes to move; stacking the channel planes
            # is the same copy 1.5x faster than .contiguous(memory_format=torch.channels_last)
            pixels = torch.stack(pixels.unbind(-3), -1).movedim(-1, -3)
        return preprocess(pixels) if pixels.dtype == torch.uint8 else pixels

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        """(..., C, H, W) uint8, or float in [-0.5, 0.5] (images()) -> (..., embed)."""
        lead = pixels.shape[:-3]
        x = self.images(pixels)
        y = self.proj(self.convs(x.reshape(-1, *x.shape[-3:])))
        return y.reshape(*lead, self.embed)


class ConvDecoder(nn.Module):
    """Linear -> (32*depth, 1, 1) -> transposed convs k(5,5,6,6) stride 2: 1 -> 5 -> 13 -> 30 -> 64.

    Returns the mean of a unit-variance Gaussian over pixels in the preprocessed scale. The layers
    and parameters are the release's; forward computes the first as one matrix product (its input
    is 1x1), the last two by column phases (transposed_conv_stride2), the biases outside the
    convolution kernels: the same sums, in another order.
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
        """(..., inp) -> (..., C, 64, 64) pixel means (channels-last strides when channels_last)."""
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
        h = F.relu(h)
        # Biases are added outside the convolution kernels: oneDNN's transposed convolutions were
        # up to 7x slower forward and 2x slower backward with one (bf16 worst). Under autocast the
        # fp32 bias makes the sum fp32, which is also what the image log-likelihood needs.
        for conv in (self.deconvs[2], self.deconvs[4]):
            h = F.relu(add_channel_bias(transposed_conv_stride2(h, conv.weight), conv.bias))
        last = self.deconvs[6]
        y = add_channel_bias(transposed_conv_stride2(h, last.weight), last.bias)
        return y.reshape(*lead, *y.shape[1:])


def add_channel_bias(y: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """y + bias.view(-1, 1, 1) for (N, C, H, W) y. Channels-last y is added to as rows of W*C
    values (the bias repeated W times): the same sums, 2-4x faster than the broadcast, whose
    innermost run is only the C channels."""
    if not (y.is_contiguous(memory_format=torch.channels_last) and y.shape[1] > 1):
        return y + bias.view(-1, 1, 1)
    n, c, h, w = y.shape
    rows = y.permute(0, 2, 3, 1).reshape(n, h, w * c)
    return (rows + bias.repeat(w)).reshape(n, h, w, c).permute(0, 3, 1, 2)


def transposed_conv_stride2(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """F.conv_transpose2d(x, weight, stride=2) without bias; by column phases where the kernel's
    width is even (column_phase_kernels), else directly."""
    if weight.shape[-1] % 2:
        return F.conv_transpose2d(x, weight, None, stride=2)
    return column_phases_to_image(F.conv_transpose2d(x, column_phase_kernels(weight), None, stride=(2, 1)))


def column_phase_kernels(weight: torch.Tensor) -> torch.Tensor:
    """A stride-2 transposed convolution's kernel (in, out, k, k), k even, as the kernel of its two
    column phases, (in, 2 * out, k, k/2), output channel (q, c), for stride (2, 1).

    Output column 2n + q of the stride-2 layer is sum_b x[n - b] w[2b + q]: a stride-1 transposed
    convolution along the columns with kernel w[..., q::2]. One such layer with 2x the output
    channels does the stride-2 layer's products (the same FLOPs) 2-2.5x faster forward on these
    CPUs (3 or 8 output channels vectorise badly), and in channels-last memory its output already
    is the image (column_phases_to_image), so nothing is interleaved.
    """
    cin, cout, k, kw = weight.shape
    assert kw % 2 == 0, kw
    return weight.reshape(cin, cout, k, kw // 2, 2).permute(0, 4, 1, 2, 3).reshape(cin, 2 * cout, k, kw // 2)


def column_phases_to_image(phases: torch.Tensor) -> torch.Tensor:
    """(N, 2*C, H, W) column phases (channel (q, c)) -> (N, C, H, 2W) image; a view when the
    phases are channels-last (memory (n, h, w, q, c) is the image's (n, h, 2w + q, c))."""
    n, c2, h, w = phases.shape
    return phases.permute(0, 2, 3, 1).reshape(n, h, 2 * w, c2 // 2).permute(0, 3, 1, 2)


LOG_2PI = 1.8378770664093453


def gaussian_image_log_prob(mean: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """log N(target; mean, 1) summed over (C, H, W), constant included (release decoder dist)."""
    if mean.dim() >= 3 and mean.shape[-3] > 1 and mean.stride(-3) == 1:
        # Channels-last means: sum over (H, W, C), their memory order, so the loss, its gradient
        # and the decoder's backward all run on contiguous memory (the sum is the same terms).
        mean, target = mean.movedim(-3, -1), target.movedim(-3, -1)
    # fp32 even under autocast; one fused kernel each way
    sq = F.mse_loss(mean.float(), target.float(), reduction="none").sum((-3, -2, -1))
    return -0.5 * sq - 0.5 * LOG_2PI * mean.shape[-3:].numel()
