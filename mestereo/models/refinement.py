"""Residual refinement of a disparity: iterations on a local cost lookup, and one step on a warped-feature cost."""

from __future__ import annotations

import torch
from torch import nn

from mestereo.geometry.warp import warp_right_to_left
from mestereo.models.lookup import lookup_cost


def separable_block(in_channels: int, channels: int) -> nn.Sequential:
    """1x1 in, then two depthwise 3x3 (the second dilated by 2) each followed by a 1x1: a 7x7 reach for the
    price of a few 1x1 convolutions (full 3x3 convolutions at 1/4 of a 741x500 image cost ten times more)."""
    act = nn.SiLU
    return nn.Sequential(
        nn.Conv2d(in_channels, channels, 1), act(),
        nn.Conv2d(channels, channels, 3, padding=1, groups=channels), nn.Conv2d(channels, channels, 1), act(),
        nn.Conv2d(channels, channels, 3, padding=2, dilation=2, groups=channels), nn.Conv2d(channels, channels, 1),
    )


def zero_conv(in_channels: int, out_channels: int = 1) -> nn.Conv2d:
    """A 3x3 convolution that starts at zero: a residual head that changes nothing until it has learned."""
    conv = nn.Conv2d(in_channels, out_channels, 3, padding=1)
    nn.init.zeros_(conv.weight)
    nn.init.zeros_(conv.bias)
    return conv


class LocalRefinement(nn.Module):
    """Iterative residual updates of a coarse disparity, each reading the cost volume around the current estimate.

    Every iteration looks up the volume in ``radius`` candidates around the (detached) estimate
    (:func:`~mestereo.models.lookup.lookup_cost`), updates a hidden state from the lookup, the
    estimate and optional extra maps (hints), and adds a residual to the estimate (RAFT-Stereo's
    scheme, with separable convolutions for a CPU).

    Args:
        context_channels: width of the context features that start the hidden state.
        candidates: ``D`` of the volume (the estimate is normalised by it).
        radius: lookup radius in candidate steps.
        iterations: number of updates.
        extra_channels: width of the extra maps given to every update.

    Shapes:
        ``volume (B, D, h, w)``, ``disparity (B, 1, h, w)``, ``context (B, C, h, w)``, ``extra (B, E, h, w)``
        -> a list of ``iterations`` estimates ``(B, 1, h, w)`` and the last hidden state ``(B, C, h, w)``.

    Example:
        >>> ref = LocalRefinement(8, candidates=12, radius=2, iterations=3)
        >>> steps, hidden = ref(torch.rand(1, 12, 5, 7), torch.rand(1, 1, 5, 7) * 11, torch.rand(1, 8, 5, 7))
        >>> len(steps), steps[-1].shape, hidden.shape
        (3, torch.Size([1, 1, 5, 7]), torch.Size([1, 8, 5, 7]))
    """

    def __init__(self, context_channels: int, candidates: int, radius: int = 4, iterations: int = 3,
                 extra_channels: int = 0) -> None:
        super().__init__()
        if iterations < 1 or radius < 0 or candidates < 1:
            raise ValueError(f"need iterations >= 1, radius >= 0, candidates >= 1; got {iterations}, {radius}, "
                             f"{candidates}")
        self.radius, self.iterations, self.candidates = int(radius), int(iterations), int(candidates)
        self.extra_channels = int(extra_channels)
        inputs = 2 * self.radius + 1 + 1 + self.extra_channels + context_channels
        self.update = separable_block(inputs, context_channels)
        self.delta = zero_conv(context_channels)

    def forward(self, volume: torch.Tensor, disparity: torch.Tensor, context: torch.Tensor,
                extra: torch.Tensor | None = None) -> tuple[list[torch.Tensor], torch.Tensor]:
        if (extra is None) != (self.extra_channels == 0):
            raise ValueError(f"this refinement takes {self.extra_channels} extra channels, got "
                             f"{None if extra is None else tuple(extra.shape)}")
        hidden, estimates = context, []
        for _ in range(self.iterations):
            start = disparity.detach()  # each update is judged on its own, as in RAFT
            parts = [lookup_cost(volume, start, self.radius), start / self.candidates, hidden]
            if extra is not None:
                parts.append(extra)
            hidden = hidden + self.update(torch.cat(parts, dim=1))
            disparity = start + self.delta(hidden)
            estimates.append(disparity)
        return estimates, hidden


def warp_cost(left: torch.Tensor, right: torch.Tensor, disparity: torch.Tensor, radius: int) -> torch.Tensor:
    """Mean over channels of ``left(x) * right(x - d(x) - k)`` for ``k = -radius ... radius`` (bilinear in x).

    A cost for sub-candidate corrections around a disparity estimate: where the right features are
    sampled outside the view they count as zeros.

    Example:
        >>> right = torch.arange(6.0).view(1, 1, 1, 6)
        >>> warp_cost(right.roll(1, -1), right, torch.ones(1, 1, 1, 6), 0)[0, 0, 0, 1:].round().tolist()
        [0.0, 1.0, 4.0, 9.0, 16.0]
    """
    costs = [(left * warp_right_to_left(right, disparity + k)[0]).mean(1) for k in range(-int(radius), int(radius) + 1)]
    return torch.stack(costs, 1)


class WarpedRefinement(nn.Module):
    """One residual step at a finer resolution, on a ``±radius`` px cost of warped features: structures thinner
    than a coarse pixel (a spoke at 1/4 is a fraction of a pixel) get their disparity here.

    Shapes:
        ``left, right (B, C, h, w)`` features, ``disparity (B, 1, h, w)`` in these pixels, ``extra (B, E, h, w)``
        -> ``(refined disparity (B, 1, h, w), features (B, channels, h, w))`` (the features guide the upsampling).

    Example:
        >>> step = WarpedRefinement(8, channels=8)
        >>> d, f = step(torch.rand(1, 8, 6, 10), torch.rand(1, 8, 6, 10), torch.rand(1, 1, 6, 10) * 3)
        >>> d.shape, f.shape
        (torch.Size([1, 1, 6, 10]), torch.Size([1, 8, 6, 10]))
    """

    def __init__(self, feature_channels: int, channels: int = 16, radius: int = 2, extra_channels: int = 0,
                 scale: float = 48.0) -> None:
        super().__init__()
        self.radius, self.extra_channels, self.scale = int(radius), int(extra_channels), float(scale)
        inputs = 2 * self.radius + 1 + 1 + self.extra_channels + feature_channels
        self.body = separable_block(inputs, channels)
        self.delta = zero_conv(channels)

    def forward(self, left: torch.Tensor, right: torch.Tensor, disparity: torch.Tensor,
                extra: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        parts = [warp_cost(left, right, disparity, self.radius), disparity / self.scale, left]
        if extra is not None:
            parts.append(extra)
        features = self.body(torch.cat(parts, dim=1))
        return disparity + self.delta(features), features
