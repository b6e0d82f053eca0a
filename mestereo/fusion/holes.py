"""Filling invalid (NaN) disparities before filtering, so that NaN never spreads to valid pixels."""

from __future__ import annotations

import torch

from mestereo.fusion.pyramid import pyr_down, pyr_up


def push_pull_fill(x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Fill the pixels where ``valid`` is false from their valid surroundings (push–pull interpolation).

    Valid pixels keep their values; each invalid one takes the normalised Gaussian-pyramid average of
    the valid pixels around it, from the finest level that has any. An image with no valid pixel
    becomes 0.

    Args:
        x: ``(B, C, H, W)``; its values at invalid pixels are ignored (they may be NaN).
        valid: bool ``(B, C, H, W)``.

    Example:
        >>> x = torch.tensor([[1.0, float("nan"), 3.0]]).expand(3, 3).reshape(1, 1, 3, 3)
        >>> push_pull_fill(x, x.isfinite())[0, 0, 1, 1].item()
        2.0
    """
    v = valid.to(x.dtype)
    num = [torch.where(valid, x, torch.zeros_like(x))]
    den = [v]
    while min(num[-1].shape[-2:]) > 1:
        both = pyr_down(torch.cat([num[-1], den[-1]], dim=1))
        c = x.shape[1]
        num.append(both[:, :c])
        den.append(both[:, c:])
    estimate = None
    for n, d in zip(reversed(num), reversed(den)):
        has = d > 1e-8
        own = n / torch.where(has, d, torch.ones_like(d))
        if estimate is None:
            estimate = torch.where(has, own, torch.zeros_like(own))
        else:
            estimate = torch.where(has, own, pyr_up(estimate, tuple(n.shape[-2:])))
    return torch.where(valid, x, estimate)


def fill_across_exposures(disparities: torch.Tensor, valid: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Give each invalid disparity the weighted mean of the exposures valid at that pixel.

    Pixels where no exposure is valid are filled spatially with :func:`push_pull_fill`.

    Args:
        disparities: ``(B, N, 1, H, W)`` (NaN where invalid).
        valid: bool ``(B, N, 1, H, W)``.
        weights: ``(B, N, 1, H, W)``, used where valid.
    """
    w = torch.where(valid, weights, torch.zeros_like(weights))
    d = torch.where(valid, disparities, torch.zeros_like(disparities))
    total = w.sum(1, keepdim=True)
    any_valid = valid.any(1, keepdim=True)
    mean = (w * d).sum(1, keepdim=True) / torch.where(total > 0, total, torch.ones_like(total))
    # where the weights of the valid exposures are all zero, fall back to their plain mean
    count = valid.sum(1, keepdim=True).to(d.dtype)
    plain = d.sum(1, keepdim=True) / count.clamp_min(1)
    mean = torch.where(total > 0, mean, plain)
    if torch.compiler.is_compiling() or any_valid.is_meta or not bool(any_valid.all()):
        mean = push_pull_fill(mean[:, 0], any_valid[:, 0]).unsqueeze(1)
    return torch.where(valid, disparities, mean.expand_as(disparities))
