"""Residual refinement of a disparity: iterations on a local cost lookup, and one step on a warped-feature cost."""

from __future__ import annotations

import torch
import torch.nn.functional as F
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


def _cat_like(parts: list[torch.Tensor], like: torch.Tensor) -> torch.Tensor:
    """``torch.cat(parts, 1)``; in inference laid out channels-last when ``like`` is (the convolutions that
    follow run faster on it, and no layout conversion is needed inside them)."""
    needs_grad = torch.is_grad_enabled() and any(p.requires_grad for p in parts)
    if needs_grad or not like.is_contiguous(memory_format=torch.channels_last) or like.is_contiguous():
        return torch.cat(parts, dim=1)
    b, _, h, w = parts[0].shape
    out = torch.empty((b, sum(p.shape[1] for p in parts), h, w), dtype=parts[0].dtype, device=parts[0].device,
                      memory_format=torch.channels_last)
    return torch.cat(parts, dim=1, out=out)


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
            hidden = hidden + self.update(_cat_like(parts, hidden))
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
    radius = int(radius)
    needs_grad = torch.is_grad_enabled() and any(t.requires_grad for t in (left, right, disparity))
    if needs_grad or left.shape != right.shape or not bool(torch.isfinite(disparity).all()):
        costs = [(left * warp_right_to_left(right, disparity + k)[0]).mean(1) for k in range(-radius, radius + 1)]
        return torch.stack(costs, 1)
    return _gathered_warp_cost(left, right, disparity, radius)


def _gathered_warp_cost(left: torch.Tensor, right: torch.Tensor, disparity: torch.Tensor, radius: int,
                        budget: int = 1 << 20) -> torch.Tensor:
    """:func:`warp_cost` without autograd, from integer-column products (the same within float rounding).

    The ``2 * radius + 1`` samples at ``x - d - k`` share one fractional part ``f``: each is
    ``(1 - f) * right[m] + f * right[m + 1]`` at integer columns ``m``, so every cost is the same blend
    of two of the ``2 * radius + 2`` products ``left(x) . right(m)`` at the consecutive columns
    ``m = floor(x - d) - radius ... floor(x - d) + radius + 1``. Those columns' features are one contiguous
    run of the channels-last right row (zero-padded), so each pixel gathers its run with one index and one
    small matrix product gives its taps: no bilinear sample of every channel, no product it does not use.
    Pixels go in chunks of about ``budget`` gathered values, so memory stays bounded at any size.
    """
    b, c, h, w = left.shape
    taps = 2 * radius + 2
    xs = torch.arange(w, device=left.device, dtype=left.dtype).view(1, 1, 1, w)
    position = xs - disparity
    low = position.floor()
    frac = position - low
    own = left.permute(0, 2, 3, 1).reshape(-1, c)
    # each row padded with `taps` zero columns on both sides: a run that starts beyond them reads zeros only, so
    # the start is clamped to them and out-of-view columns need no mask
    padded = F.pad(right.permute(0, 2, 3, 1).reshape(b * h, w, c), (0, 0, taps, taps))
    row = w + 2 * taps
    runs = padded.view(-1).as_strided((b * h * row - taps + 1, taps * c), (c, 1))  # run j: columns j ... j + taps - 1
    start = (low.reshape(b * h, w).long() - radius).clamp_(-taps, w).add_(taps)
    start = start.add_(torch.arange(b * h, device=left.device).view(-1, 1) * row).view(-1)
    products = left.new_empty(b * h * w, taps, 1)
    chunk = max(1, budget // (taps * c))
    for first in range(0, b * h * w, chunk):
        pixels = slice(first, min(b * h * w, first + chunk))
        gathered = runs.index_select(0, start[pixels]).view(-1, taps, c)
        torch.bmm(gathered, own[pixels].unsqueeze(-1), out=products[pixels])
    products = products.view(b, h, w, taps).permute(3, 0, 1, 2).unsqueeze(2).div_(c)  # (taps, B, 1, H, W)
    costs = [(1 - frac) * products[radius - k] + frac * products[radius - k + 1] for k in range(-radius, radius + 1)]
    return torch.cat(costs, 1)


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
        features = self.body(_cat_like(parts, left))
        return disparity + self.delta(features), features
