"""The share of bad pixels (off by more than a threshold, or a hole) over any region of the ground truth."""

from __future__ import annotations

import torch

from mestereo._checks import check_float, check_shape, check_tensor
from mestereo.metrics._reduce import masked_mean


def check_maps(**maps: torch.Tensor) -> None:
    """Every map a float ``(B, 1, H, W)`` tensor, all of one shape; errors name the argument."""
    shapes = {}
    for name, x in maps.items():
        check_tensor(x, name)
        check_shape(x, name, "B,1,H,W")
        check_float(x, name)
        shapes[name] = tuple(x.shape)
    if len(set(shapes.values())) > 1:
        raise ValueError("maps must have the same shape, got " + ", ".join(f"{k} {v}" for k, v in shapes.items()))


def known_gt(gt: torch.Tensor) -> torch.Tensor:
    """Where the ground truth is known: finite and > 0 (as in :func:`~mestereo.metrics.depth_metrics`)."""
    return torch.isfinite(gt) & (gt > 0)


def is_bad(pred: torch.Tensor, gt: torch.Tensor, threshold: float = 3.0) -> torch.Tensor:
    """Bool map: ``|pred - gt| > threshold`` or ``pred`` is a hole (not finite). Meaningful where ``gt`` is known."""
    return ~torch.isfinite(pred) | ((pred - gt).abs() > threshold)


def bad_pixel_rate(
    pred: torch.Tensor, gt: torch.Tensor, threshold: float = 3.0, valid: torch.Tensor | None = None
) -> torch.Tensor:
    """Share of the known ground-truth pixels (inside ``valid``) where ``pred`` is bad, per sample.

    A pixel is bad when it is off by more than ``threshold`` px or a hole (NaN), as bad-k counts
    them in :func:`~mestereo.metrics.depth_metrics`; over all pixels the two agree.

    Args:
        pred: ``(B, 1, H, W)`` predicted disparity, NaN at holes.
        gt: ``(B, 1, H, W)`` ground truth, NaN/inf/<= 0 unknown.
        threshold: pixels.
        valid: optional ``(B, 1, H, W)`` bool region; NaN for a sample with no known pixel in it.

    Returns:
        ``(B,)`` tensor.

    Example:
        >>> gt = torch.tensor([[[[10.0, 10.0, 10.0, float("nan")]]]])
        >>> bad_pixel_rate(torch.tensor([[[[10.5, 14.0, float("nan"), 0.0]]]]), gt)
        tensor([0.6667])
    """
    check_maps(pred=pred, gt=gt)
    mask = known_gt(gt)
    if valid is not None:
        check_tensor(valid, "valid")
        if valid.dtype != torch.bool or valid.shape != gt.shape:
            raise ValueError(f"valid must be a bool tensor of shape {tuple(gt.shape)}, got {valid.dtype} "
                             f"{tuple(valid.shape)}")
        mask = mask & valid
    return masked_mean(is_bad(pred, gt, threshold).to(torch.float32), mask)
