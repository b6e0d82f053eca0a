"""A small feature extractor for matching: one set of weights for both views, instance-normalised."""

from __future__ import annotations

import torch
from torch import nn

from mestereo.models.mono import IMAGENET_MEAN, IMAGENET_STD


def conv_norm_act(in_channels: int, out_channels: int, kernel_size: int = 3, stride: int = 1) -> nn.Sequential:
    """Convolution, instance norm (per image: no batch statistics, the same in training and at test), SiLU."""
    return nn.Sequential(nn.Conv2d(in_channels, out_channels, kernel_size, stride, kernel_size // 2, bias=False),
                         nn.InstanceNorm2d(out_channels, affine=True), nn.SiLU(inplace=True))


class ResidualBlock(nn.Module):
    """Two 3x3 conv-norm layers with an identity skip: ``(B, C, H, W)`` -> same shape.

    Example:
        >>> ResidualBlock(8)(torch.rand(1, 8, 6, 6)).shape
        torch.Size([1, 8, 6, 6])
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(conv_norm_act(channels, channels), conv_norm_act(channels, channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class MatchingFeatures(nn.Module):
    """RGB ``(B, 3, H, W)`` in [0, 1] -> features at 1/2 and 1/4: ``[(B, c0, H/2, W/2), (B, c1, H/4, W/4)]``.

    Correlating features of one extractor compares like with like (every efficient learned stereo
    network matches siamese features); instance norm keeps a batch of four crops from setting the
    statistics. ``H`` and ``W`` must be multiples of 4 (:class:`~mestereo.Du2CNN` pads to 32).

    Args:
        channels: widths at 1/2 and at 1/4.
        blocks: residual blocks at 1/4.

    Example:
        >>> [f.shape for f in MatchingFeatures((8, 16))(torch.rand(2, 3, 32, 48))]
        [torch.Size([2, 8, 16, 24]), torch.Size([2, 16, 8, 12])]
    """

    def __init__(self, channels: tuple[int, int] = (16, 32), blocks: int = 1) -> None:
        super().__init__()
        c0, c1 = (int(c) for c in channels)
        if min(c0, c1) < 1 or blocks < 0:
            raise ValueError(f"channels must be two positive widths and blocks >= 0, got {channels}, {blocks}")
        self.to_half = nn.Sequential(conv_norm_act(3, c0, 5, stride=2), conv_norm_act(c0, c0))
        self.to_quarter = nn.Sequential(conv_norm_act(c0, c1, 3, stride=2), *(ResidualBlock(c1) for _ in range(blocks)),
                                     nn.Conv2d(c1, c1, 1))
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.out_channels = (c0, c1)

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        if image.ndim != 4 or image.shape[1] != 3 or image.shape[-1] % 4 or image.shape[-2] % 4:
            raise ValueError(f"image must have shape (B, 3, H, W) with H, W multiples of 4, got {tuple(image.shape)}")
        half = self.to_half((image - self.mean.to(image.dtype)) / self.std.to(image.dtype))
        return [half, self.to_quarter(half)]
