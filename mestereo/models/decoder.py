"""The Du2CNN decoder: bilinear x2 steps that halve the channels, fused skips added, a non-negative disparity out."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from mestereo.models.mbconv import ConvBNAct


class UpBlock(nn.Module):
    """1x1 convolution to ``out_channels`` (at the coarse size, where it is cheap), bilinear x2, the skip added
    (through a 1x1 adapter when its width differs), then a 3x3 convolution.

    Example:
        >>> UpBlock(32, 16, skip_channels=24)(torch.rand(1, 32, 4, 6), torch.rand(1, 24, 8, 12)).shape
        torch.Size([1, 16, 8, 12])
    """

    def __init__(self, in_channels: int, out_channels: int, skip_channels: int | None = None) -> None:
        super().__init__()
        self.reduce = ConvBNAct(in_channels, out_channels, 1)
        if skip_channels is None or skip_channels == out_channels:
            self.skip = nn.Identity()
        else:
            self.skip = nn.Conv2d(skip_channels, out_channels, 1, bias=False)
        self.refine = ConvBNAct(out_channels, out_channels, 3)

    def forward(self, x: torch.Tensor, skip: torch.Tensor | None = None) -> torch.Tensor:
        x = F.interpolate(self.reduce(x), scale_factor=2.0, mode="bilinear", align_corners=False)
        if skip is not None:
            x = x + self.skip(skip)
        return self.refine(x)


class Decoder(nn.Module):
    """Fused features at 1/2 ... 1/2**L of the image -> disparity ``(B, 1, H, W)`` as a fraction of the width.

    From the deepest fused features (brought to ``channels`` by a 1x1 convolution when needed),
    each step upsamples x2 and halves the channels, adding the fused features of that resolution;
    a last step reaches the input resolution and a 3x3 convolution gives one channel. The output is
    ``softplus``: non-negative, with no upper bound (no maximum disparity). Multiply by the image
    width for pixels (:class:`~mestereo.Du2CNN` does), so one model serves any resolution.

    Args:
        skip_channels: widths of the fused features, shallowest (1/2) first.
        channels: decoder width at the deepest resolution (halved at every step, at least ``min_channels``).
        min_channels: the narrowest decoder width.
        init_disparity: disparity (fraction of the width) predicted at initialisation, a prior that
            starts training near typical values.
        upsample_disparity: stop the feature steps at 1/2 and bring the one-channel disparity map to
            the input resolution with the last bilinear x2, instead of decoding features there (full-
            resolution convolutions on a few channels are memory-bound: on a CPU this saves about a
            fifth of the compact model's time).
        head: build the one-channel disparity head; ``False`` for a decoder used only through
            :meth:`features` (context features for a matching head, at the shallowest skip's resolution
            when ``upsample_disparity``).

    Example:
        >>> dec = Decoder([16, 24, 40], channels=64)
        >>> feats = [torch.rand(1, c, 32 // 2**i, 32 // 2**i) for i, c in enumerate([16, 24, 40], start=1)]
        >>> dec(feats).shape
        torch.Size([1, 1, 32, 32])
    """

    def __init__(
        self,
        skip_channels: Sequence[int],
        channels: int = 256,
        min_channels: int = 8,
        init_disparity: float = 0.05,
        upsample_disparity: bool = False,
        head: bool = True,
    ) -> None:
        super().__init__()
        skip_channels = tuple(int(c) for c in skip_channels)
        if not skip_channels:
            raise ValueError("skip_channels must list at least one feature width")
        if channels < 1 or min_channels < 1:
            raise ValueError(f"channels and min_channels must be positive, got {channels}, {min_channels}")
        if not init_disparity > 0:
            raise ValueError(f"init_disparity must be positive, got {init_disparity}")
        deepest = skip_channels[-1]
        self.entry = nn.Identity() if deepest == channels else ConvBNAct(deepest, channels, 1)
        self.upsample_disparity = bool(upsample_disparity)
        # One step per shallower skip, then (unless the disparity is upsampled) one to the full resolution.
        skips = list(reversed(skip_channels[:-1])) + ([] if self.upsample_disparity else [None])
        widths = [max(min_channels, channels // 2**i) for i in range(len(skips) + 1)]
        self.steps = nn.ModuleList(UpBlock(widths[i], widths[i + 1], s) for i, s in enumerate(skips))
        self.out_channels = widths[-1]
        self.head = nn.Conv2d(widths[-1], 1, 3, padding=1) if head else None
        if head:
            # Small weights and softplus(bias) = init_disparity: the first predictions sit near the prior.
            with torch.no_grad():
                self.head.weight.mul_(0.1)
            nn.init.constant_(self.head.bias, math.log(math.expm1(init_disparity)))
        self.skip_channels = skip_channels

    def features(self, features: Sequence[torch.Tensor]) -> torch.Tensor:
        """The decoded features ``(B, out_channels, h, w)`` before the head."""
        if len(features) != len(self.skip_channels):
            raise ValueError(f"expected {len(self.skip_channels)} feature maps, got {len(features)}")
        x = self.entry(features[-1])
        for step, skip in zip(self.steps, list(reversed(features[:-1])) + [None]):
            x = step(x, skip)
        return x

    def forward(self, features: Sequence[torch.Tensor], offset: torch.Tensor | None = None) -> torch.Tensor:
        """``offset`` ``(B, 1, h, w)``, optional: a coarse disparity (in output units, any size) the
        decoder refines: it is resized bilinearly and added before the softplus."""
        if self.head is None:
            raise RuntimeError("this decoder was built with head=False: use features()")
        logits = self.head(self.features(features))
        if offset is not None:
            logits = logits + F.interpolate(offset, size=logits.shape[-2:], mode="bilinear", align_corners=False)
        disparity = F.softplus(logits)
        if self.upsample_disparity:
            disparity = F.interpolate(disparity, scale_factor=2.0, mode="bilinear", align_corners=False)
        return disparity
