"""Depth edges of a ground-truth disparity, the band around them, and bad-3 inside and outside it.

Blurred learned maps lose most of their accuracy next to depth discontinuities, where a global
score hides it: bad-3 in a band around the ground truth's edges, and on the rest, tells them apart.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mestereo.metrics.bad_pixels import bad_pixel_rate, check_maps, known_gt

#: Keys of :func:`edge_band_metrics`.
EDGE_KEYS = ("bad3_edge", "bad3_rest")


def depth_edges(gt: torch.Tensor, threshold: float = 1.0) -> torch.Tensor:
    """Bool ``(B, 1, H, W)``: pixels whose disparity differs from a 4-neighbour's by more than ``threshold`` px.

    The finite differences are taken between known pixels only (finite, > 0): a NaN neighbour
    makes no edge. Both pixels of a jump are marked, so the edge is symmetric about it.

    Example:
        >>> step = torch.tensor([[[[1.0, 1.0, 5.0, 5.0]]]])
        >>> depth_edges(step)[0, 0, 0].tolist()
        [False, True, True, False]
    """
    check_maps(gt=gt)
    d = torch.where(known_gt(gt), gt, torch.full_like(gt, float("nan")))
    jump_x = (d[..., :, 1:] - d[..., :, :-1]).abs() > threshold  # NaN compares False
    jump_y = (d[..., 1:, :] - d[..., :-1, :]).abs() > threshold
    edges = torch.zeros_like(gt, dtype=torch.bool)
    edges[..., :, 1:] |= jump_x
    edges[..., :, :-1] |= jump_x
    edges[..., 1:, :] |= jump_y
    edges[..., :-1, :] |= jump_y
    return edges


def edge_band(gt: torch.Tensor, threshold: float = 1.0, radius: int = 5) -> torch.Tensor:
    """Bool ``(B, 1, H, W)``: the pixels within ``radius`` px (a square window) of a depth edge.

    :func:`depth_edges` dilated by a ``(2 radius + 1)``-square (a max pool, equal to
    ``kornia.morphology.dilation`` with that kernel); ``radius=0`` gives the edges themselves.

    Args:
        gt: ``(B, 1, H, W)`` ground-truth disparity, NaN/inf/<= 0 unknown.
        threshold: the jump (px) between neighbours that makes an edge.
        radius: dilation radius in pixels, >= 0.

    Example:
        >>> gt = torch.ones(1, 1, 1, 12); gt[..., 6:] = 3.0
        >>> edge_band(gt, radius=2)[0, 0, 0].int().tolist()
        [0, 0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0]
    """
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    edges = depth_edges(gt, threshold).to(torch.float32)
    return F.max_pool2d(edges, 2 * radius + 1, stride=1, padding=radius) > 0


def edge_band_metrics(
    pred: torch.Tensor, gt: torch.Tensor, threshold: float = 1.0, radius: int = 5, bad: float = 3.0
) -> dict[str, torch.Tensor]:
    """Bad-3 (holes count as bad) inside the edge band of ``gt`` and outside it, per sample.

    Args:
        pred: ``(B, 1, H, W)`` predicted disparity, NaN at holes.
        gt: ``(B, 1, H, W)`` ground truth, NaN/inf/<= 0 unknown.
        threshold, radius: the band, see :func:`edge_band`.
        bad: the error (px) above which a pixel is bad.

    Returns:
        ``{"bad3_edge": (B,), "bad3_rest": (B,)}``; NaN for a region with no known pixel.

    Example:
        >>> gt = torch.ones(1, 1, 8, 40); gt[..., 20:] = 30.0
        >>> pred = gt.clone(); pred[..., 18:22] = 15.0  # wrong only at the edge
        >>> {k: v.item() for k, v in edge_band_metrics(pred, gt).items()}
        {'bad3_edge': 0.3333333432674408, 'bad3_rest': 0.0}
    """
    check_maps(pred=pred, gt=gt)
    band = edge_band(gt, threshold, radius)
    return {"bad3_edge": bad_pixel_rate(pred, gt, bad, band), "bad3_rest": bad_pixel_rate(pred, gt, bad, ~band)}
