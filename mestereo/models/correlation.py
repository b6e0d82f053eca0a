"""Horizontal correlation of left and right features: a cost volume over candidate disparities."""

from __future__ import annotations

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
    padded = F.pad(right, (d_max - 1, 0))  # zeros where the candidate leaves the right view
    costs = [(left * padded[..., d_max - 1 - d:d_max - 1 - d + w]).mean(1) for d in range(d_max)]
    volume = torch.stack(costs, 1)
    if left.is_contiguous(memory_format=torch.channels_last) and not left.is_contiguous():
        # keep the layout of the features it is concatenated with (no conversions in the next convolutions)
        volume = volume.contiguous(memory_format=torch.channels_last)
    return volume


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
