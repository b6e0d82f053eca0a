"""Horizontal correlation of left and right features: a cost volume over candidate disparities."""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_float, check_integer, check_shape, check_tensor


def correlation_1d(left: torch.Tensor, right: torch.Tensor, max_disparity: int) -> torch.Tensor:
    """Mean over channels of ``left(x) * right(x - d)`` for ``d = 0 ... max_disparity - 1``.

    Rectified views match along rows, the right image's point lying ``d`` pixels to the left of
    the left image's; channel ``d`` of the result scores that candidate at every left pixel. Where
    ``x - d`` falls outside the right view the score is 0. Differentiable in both inputs.

    Args:
        left, right: features ``(B, C, H, W)`` of the two views, same shape, floating point.
        max_disparity: number of candidate disparities (``>= 1``), in pixels of these features.

    Returns:
        ``(B, max_disparity, H, W)``.

    Example:
        >>> right = torch.arange(5.0).view(1, 1, 1, 5)
        >>> correlation_1d(right.roll(1, -1), right, 2)[0, :, 0]  # left = right moved one pixel to the right
        tensor([[ 0.,  0.,  2.,  6., 12.],
                [ 0.,  0.,  1.,  4.,  9.]])
    """
    for name, x in (("left", left), ("right", right)):
        check_tensor(x, name)
        check_shape(x, name, "B,C,H,W")
        check_float(x, name)
    if left.shape != right.shape:
        raise ValueError(f"left and right must have one shape, got {tuple(left.shape)} and {tuple(right.shape)}")
    d_max, w = check_integer(max_disparity, "max_disparity"), left.shape[-1]
    if torch.is_grad_enabled() and (left.requires_grad or right.requires_grad):
        padded = F.pad(right, (d_max - 1, 0))  # zeros where the candidate leaves the right view
        costs = [(left * padded[..., d_max - 1 - d:d_max - 1 - d + w]).mean(1) for d in range(d_max)]
        volume = torch.stack(costs, 1)
    else:  # inference: the same sums as matrix products of row tiles (several times faster on a CPU)
        volume = band_products(left, right, 0, d_max - 1) / left.shape[1]
    if left.is_contiguous(memory_format=torch.channels_last) and not left.is_contiguous():
        # keep the layout of the features it is concatenated with (no conversions in the next convolutions)
        return volume.contiguous(memory_format=torch.channels_last)
    return volume.contiguous()


def band_products(left: torch.Tensor, right: torch.Tensor, low: int, high: int, budget: int = 1 << 22) -> torch.Tensor:
    """Channel sums ``sum_c left(x) * right(x - e)`` for offsets ``e = low ... high``: ``(B, high - low + 1, H, W)``.

    Channel ``k`` holds offset ``low + k``; where ``x - e`` leaves the right view the product is 0.
    Computed as matrix products (see :func:`tiled_products`); used without autograd (the inference
    path of :func:`correlation_1d`), the same within float rounding as the direct sums. The result is laid
    out channels-last.

    Example:
        >>> right = torch.arange(5.0).view(1, 1, 1, 5)
        >>> band_products(right.roll(1, -1), right, -1, 1)[0, :, 0]
        tensor([[ 4.,  0.,  3.,  8.,  0.],
                [ 0.,  0.,  2.,  6., 12.],
                [ 0.,  0.,  1.,  4.,  9.]])
    """
    b, c, h, w = left.shape
    low, high = int(low), int(high)
    out = left.new_empty(b * h, w, high - low + 1)
    for rows, products, tiled in tiled_products(left, right, low, high, budget):
        s = products.stride()
        # offset e sits at column j = x + hi - e of tile row x: a diagonal band of the product matrix
        band = products.as_strided((products.shape[0], tiled.tiles, tiled.tile, tiled.span),
                                   (s[0], s[1], s[2] + s[3], s[3]))
        band = band[..., tiled.hi - high:tiled.hi - low + 1].flip(-1).reshape(products.shape[0], -1, high - low + 1)
        out[rows] = band[:, :w]
    return out.view(b, h, w, -1).permute(0, 3, 1, 2)


class _Tiling(NamedTuple):
    tile: int
    tiles: int
    window: int
    span: int
    hi: int


def tiled_products(left: torch.Tensor, right: torch.Tensor, low: int, high: int, budget: int = 1 << 22):
    """The products ``left(x) . right(x - e)`` for offsets ``e`` in ``[low, high]`` as row-tile matrix products.

    Each image row is cut into tiles of ``T`` pixels (``T`` = the number of offsets, the range
    extended to hold 0); a tile's features ``(T, C)`` times the right features it can reach
    ``(C, 2T - 1)`` give every product it needs: twice the multiply-adds of the direct sums, at the
    machine's matrix-product rate. Yields, for chunks of the ``B * H`` rows of about ``budget``
    products each (so that memory stays bounded at any image size), ``(rows, products, tiling)``:
    ``rows`` a slice of the flattened ``B * H`` rows, ``products`` ``(len(rows), tiles, T, window)``
    where ``products[r, t, x, j] = left(t*T + x) . right(t*T + x' )`` with ``x' = j - tiling.hi`` (zero
    outside the right view), so offset ``e`` of pixel ``t*T + x`` is at ``j = x + tiling.hi - e``.
    """
    b, c, h, w = left.shape
    if high < low:
        raise ValueError(f"high must be at least low, got low={low}, high={high}")
    lo, hi = min(int(low), 0), max(int(high), 0)  # the range holds 0, so the padding below is never negative
    span = hi - lo + 1
    tile = span
    tiles = math.ceil(w / tile)
    window = tile + span - 1
    lv = F.pad(left.permute(0, 2, 3, 1), (0, 0, 0, tiles * tile - w)).reshape(b * h, tiles, tile, c)
    # right padded so that tile t reads its window at padded columns t*tile ... t*tile + window - 1
    rv = F.pad(right.permute(0, 2, 3, 1), (0, 0, hi, tiles * tile - w - lo)).reshape(b * h, -1, c)
    chunk = max(1, budget // max(1, tiles * tile * window))
    tiling = _Tiling(tile, tiles, window, span, hi)
    for start in range(0, b * h, chunk):
        rows = slice(start, min(b * h, start + chunk))
        windows = rv[rows].unfold(1, window, tile)  # (rows, tiles, C, window)
        yield rows, torch.matmul(lv[rows], windows), tiling


class Correlation1D(nn.Module):
    """Module form of :func:`correlation_1d`: ``(left, right)`` ``(B, C, H, W)`` -> ``(B, max_disparity, H, W)``.

    Example:
        >>> Correlation1D(4)(torch.rand(2, 8, 6, 10), torch.rand(2, 8, 6, 10)).shape
        torch.Size([2, 4, 6, 10])
    """

    def __init__(self, max_disparity: int) -> None:
        super().__init__()
        self.max_disparity = check_integer(max_disparity, "max_disparity")

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        return correlation_1d(left, right, self.max_disparity)

    def extra_repr(self) -> str:
        return f"max_disparity={self.max_disparity}"
