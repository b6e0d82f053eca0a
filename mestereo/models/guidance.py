"""Sparse hints from a classical matcher for a learned one (Guided Stereo Matching, Poggi et al. 2019)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mestereo._checks import check_float, check_shape, check_tensor
from mestereo.numerics import exp_floored


def pool_hints(hints: torch.Tensor, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Full-resolution hints ``(B, 1, H, W)`` (pixels, NaN = none) -> their mean over each ``factor x factor``
    cell, in the cell's pixels, and the share of the cell that had a hint: two ``(B, 1, H/f, W/f)`` maps.

    Example:
        >>> h = torch.tensor([[[[8.0, float("nan")], [8.0, 4.0]]]])
        >>> [t.flatten().tolist() for t in pool_hints(h, 2)]
        [[3.3333332538604736], [0.75]]
    """
    check_tensor(hints, "hints")
    check_shape(hints, "hints", "B,1,H,W")
    check_float(hints, "hints")
    valid = torch.isfinite(hints).to(hints.dtype)
    total = F.avg_pool2d(hints.nan_to_num(0.0) * valid, factor)
    share = F.avg_pool2d(valid, factor)
    return total / share.clamp(min=1e-6) / factor, share


def hint_peaks(candidates: int, hints: torch.Tensor, valid: torch.Tensor, width: float = 1.0) -> torch.Tensor:
    """``valid * exp(-(d - hint)**2 / (2 width**2))`` for every candidate ``d``: ``(B, candidates, h, w)``.

    Added (with a learned gain) to a cost volume's scores, it is the logarithm of Guided Stereo
    Matching's multiplicative Gaussian modulation: where a hint is valid the candidates near it win.

    Example:
        >>> hint_peaks(3, torch.ones(1, 1, 1, 1), torch.ones(1, 1, 1, 1)).flatten()
        tensor([0.6065, 1.0000, 0.6065])
    """
    d = torch.arange(candidates, device=hints.device, dtype=hints.dtype).view(1, -1, 1, 1)
    return valid * exp_floored(-((d - hints.nan_to_num(0.0)) ** 2) / (2 * width**2))


def drop_hints(hints: torch.Tensor, keep: tuple[float, float], none: float, generator=None) -> torch.Tensor:
    """Training-time dropout of hints ``(B, 1, H, W)``: per pair a share in ``keep`` is kept at random, and
    with probability ``none`` the pair gets no hint at all, so the network learns to use hints, not copy them."""
    b = hints.shape[0]
    options = {"device": hints.device, "dtype": hints.dtype, "generator": generator}
    share = torch.rand(b, 1, 1, 1, **options) * (keep[1] - keep[0]) + keep[0]
    share = share * (torch.rand(b, 1, 1, 1, **options) >= none)
    kept = torch.rand(hints.shape, **options) < share
    return torch.where(kept, hints, torch.full_like(hints, float("nan")))


def trust_hints(disparity: torch.Tensor, hints: torch.Tensor, tolerance: float) -> torch.Tensor:
    """Where a hint is valid and ``disparity`` departs from it by more than ``tolerance`` px, take the hint.

    The network refines the hints it agrees with and keeps its own value where there is none; where the two
    disagree by more than ``tolerance`` the left-right-checked classical match wins. The hints reach the
    network pooled to 1/4 of the resolution, which blends both sides of a depth edge; this keeps their full
    resolution. ``(B, 1, H, W)`` both, a hint that is not finite = no hint (a NaN of the network stays NaN);
    returns ``(B, 1, H, W)`` in the wider of the two dtypes.

    Example:
        >>> d = torch.tensor([[[[10.0, 10.0, 10.0]]]])
        >>> trust_hints(d, torch.tensor([[[[11.0, 20.0, float("nan")]]]]), 3.0).flatten().tolist()
        [10.0, 20.0, 10.0]
    """
    check_tensor(disparity, "disparity")
    check_tensor(hints, "hints")
    check_shape(disparity, "disparity", "B,1,H,W")
    if hints.shape != disparity.shape:
        raise ValueError(f"hints {tuple(hints.shape)} must have the shape of disparity {tuple(disparity.shape)}")
    check_float(disparity, "disparity")
    check_float(hints, "hints")
    check_tolerance(tolerance, "tolerance")
    # the wider of the two dtypes: a bfloat16 output (autocast) must not round the hints it takes
    dtype = torch.promote_types(disparity.dtype, hints.dtype)
    disparity, hints = disparity.to(dtype), hints.to(dtype)
    return torch.where(hints.isfinite() & ((disparity - hints).abs() > tolerance), hints, disparity)


def check_tolerance(value: object, name: str) -> float:
    """``value`` as a tolerance in pixels: a real number ``>= 0`` (``TypeError`` / ``ValueError`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name} must be a number of pixels, got {type(value).__name__} {value!r}")
    if not value >= 0:
        raise ValueError(f"{name} must be a number of pixels >= 0, got {value!r}")
    return float(value)
