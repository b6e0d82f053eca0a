"""Scores without ground truth: left-right consistent pixels of a matcher, and agreement with them.

Where a classical matcher's left and right maps agree, it is nearly always right; the share of
those pixels where another method comes within a tolerance of it measures that method on real
captures that have no ground truth.
"""

from __future__ import annotations

import torch

from mestereo.metrics._reduce import masked_mean
from mestereo.metrics.bad_pixels import check_maps


def sample_rows(values: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``values`` ``(B, 1, H, W)`` read at the fractional columns ``x`` (same shape) of each row, linearly;
    NaN where ``x`` is outside ``[0, W - 1]`` or a neighbour used is NaN."""
    width = values.shape[-1]
    inside = torch.isfinite(x) & (x >= 0) & (x <= width - 1)
    x = torch.where(inside, x, torch.zeros_like(x))
    left = x.floor().clamp(max=width - 1)
    right = (left + 1).clamp(max=width - 1)
    t = x - left
    a = values.gather(-1, left.long())
    b = values.gather(-1, right.long())
    # at an integer column (t = 0) only the column itself counts, so a NaN right neighbour is harmless
    b = torch.where(t > 0, b, a)
    out = a + t * (b - a)
    return torch.where(inside, out, torch.full_like(out, float("nan")))


def lr_consistent(disparity: torch.Tensor, disparity_right: torch.Tensor, max_diff: float = 1.0) -> torch.Tensor:
    """Bool ``(B, 1, H, W)``: left pixels with ``|d_L(x) - d_R(x - d_L(x))| <= max_diff``.

    ``d_R`` is read with linear interpolation along the row; a left hole, a match outside the
    right view, or a NaN right neighbour makes the pixel inconsistent.

    Args:
        disparity: left-view disparity ``(B, 1, H, W)``, NaN at holes.
        disparity_right: right-view disparity (right pixel ``x`` matches left ``x + d``), same shape.
        max_diff: tolerance in pixels.

    Example:
        >>> dl = torch.tensor([[[[0.0, 1.0, 1.0, 3.0]]]]); dr = torch.tensor([[[[1.0, 1.0, 1.0, 1.0]]]])
        >>> lr_consistent(dl, dr)[0, 0, 0].tolist()
        [True, True, True, False]
    """
    check_maps(disparity=disparity, disparity_right=disparity_right)
    columns = torch.arange(disparity.shape[-1], device=disparity.device, dtype=disparity.dtype)
    back = sample_rows(disparity_right, columns - disparity)
    return (disparity - back).abs() <= max_diff  # NaN (hole, outside) compares False


def agreement_rate(
    pred: torch.Tensor, reference: torch.Tensor, mask: torch.Tensor, tolerance: float = 2.0
) -> torch.Tensor:
    """Share of the ``mask`` pixels where ``pred`` is within ``tolerance`` px of ``reference``, per sample.

    A hole in ``pred`` disagrees; NaN where the mask is empty.

    Args:
        pred, reference: ``(B, 1, H, W)`` disparities.
        mask: ``(B, 1, H, W)`` bool, the pixels to score (e.g. :func:`lr_consistent` of the reference).
        tolerance: pixels.

    Example:
        >>> ref = torch.full((1, 1, 1, 4), 10.0); pred = torch.tensor([[[[10.0, 11.5, 13.0, 99.0]]]])
        >>> agreement_rate(pred, ref, torch.tensor([[[[True, True, True, False]]]]))
        tensor([0.6667])
    """
    check_maps(pred=pred, reference=reference)
    if mask.dtype != torch.bool or mask.shape != pred.shape:
        raise ValueError(f"mask must be a bool tensor of shape {tuple(pred.shape)}, got {mask.dtype} "
                         f"{tuple(mask.shape)}")
    close = (pred - reference).abs() <= tolerance
    return masked_mean(close.to(torch.float32), mask)
