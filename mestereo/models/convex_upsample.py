"""Convex upsampling: every fine pixel a learned convex combination of its 3x3 coarse neighbours.

Bilinear upsampling of a coarse disparity blends the two sides of a depth edge; a convex
combination with learned weights can copy one side instead (RAFT-Stereo's upsampling).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_float, check_integer, check_shape, check_tensor


def convex_upsample(x: torch.Tensor, mask: torch.Tensor, factor: int) -> torch.Tensor:
    """Upsample ``x`` by ``factor`` with per-pixel convex weights over the 3x3 coarse neighbourhood.

    Fine pixel ``(i, j)`` of coarse cell ``(y, x)`` is ``sum_k softmax_k(mask) * x[y + dy_k, x + dx_k]``
    over the nine neighbours ``k`` (the border replicated), so it lies within its neighbours' range.
    The values are not rescaled: multiply a disparity by ``factor`` for fine pixels.

    Args:
        x: ``(B, C, h, w)`` coarse map.
        mask: ``(B, 9 * factor**2, h, w)`` logits, neighbour-major (channel ``k * factor**2 + i * factor + j``).
        factor: integer upsampling factor (>= 1).

    Returns:
        ``(B, C, h * factor, w * factor)``.

    Example:
        >>> x = torch.arange(4.0).view(1, 1, 2, 2)
        >>> convex_upsample(x, torch.zeros(1, 9 * 4, 2, 2), 2).shape
        torch.Size([1, 1, 4, 4])
    """
    check_tensor(x, "x")
    check_tensor(mask, "mask")
    check_shape(x, "x", "B,C,H,W")
    check_float(x, "x")
    check_float(mask, "mask")
    factor = check_integer(factor, "factor")
    b, c, h, w = x.shape
    if mask.shape != (b, 9 * factor**2, h, w):
        raise ValueError(f"mask must have shape {(b, 9 * factor**2, h, w)} for x {tuple(x.shape)} and factor "
                         f"{factor}, got {tuple(mask.shape)}")
    if not (torch.is_grad_enabled() and (x.requires_grad or mask.requires_grad)):
        return _convex_upsample_planes(x, mask, factor)
    weights = mask.view(b, 1, 9, factor, factor, h, w).softmax(dim=2)
    neighbours = F.unfold(F.pad(x, (1, 1, 1, 1), mode="replicate"), 3).view(b, c, 9, 1, 1, h, w)
    fine = (weights * neighbours).sum(dim=2)  # (B, C, f, f, h, w)
    return fine.permute(0, 1, 4, 2, 5, 3).reshape(b, c, h * factor, w * factor)


def _convex_upsample_planes(x: torch.Tensor, mask: torch.Tensor, factor: int, scale: float = 1.0,
                            inplace: bool = False) -> torch.Tensor:
    """:func:`convex_upsample` of ``scale * mask`` without autograd: the softmax and the weighted sum one
    neighbour plane at a time (no nine-fold copies of ``x``); the same within float rounding.
    ``inplace=True``: ``mask`` is a temporary of the caller's and may be overwritten."""
    b, c, h, w = x.shape
    logits = mask.contiguous().view(b, 9, factor * factor, h, w)
    if inplace or logits.data_ptr() != mask.data_ptr():  # a copy of its own (or a temporary): in place
        weights = logits.sub_(logits.amax(1, keepdim=True)).mul_(scale).exp_()
    else:
        weights = (logits - logits.amax(1, keepdim=True)).mul_(scale).exp_()
    padded = F.pad(x, (1, 1, 1, 1), mode="replicate")
    fine = x.new_zeros(b, c, factor * factor, h, w)
    for k in range(9):
        dy, dx = divmod(k, 3)
        fine.addcmul_(weights[:, k].unsqueeze(1), padded[:, :, dy:dy + h, dx:dx + w].unsqueeze(2))
    fine.div_(weights.sum(1).unsqueeze(1))
    return fine.view(b, c, factor, factor, h, w).permute(0, 1, 4, 2, 5, 3).reshape(b, c, h * factor, w * factor)


class ConvexUpsample(nn.Module):
    """Predict the convex mask from features and upsample a disparity: ``(disparity, features)`` -> fine disparity.

    ``disparity`` ``(B, 1, h, w)`` in coarse pixels comes out ``(B, 1, h * factor, w * factor)`` in fine
    pixels (multiplied by ``factor``). The mask head (3x3 conv, ReLU, 1x1 conv) starts at zero: equal
    weights, a 3x3 box average, until it has learned where the edges are.

    Args:
        channels: width of the guiding features ``(B, channels, h, w)``.
        factor: upsampling factor.
        hidden: width of the mask head.

    Example:
        >>> up = ConvexUpsample(16, 4)
        >>> up(torch.rand(1, 1, 6, 8), torch.rand(1, 16, 6, 8)).shape
        torch.Size([1, 1, 24, 32])
    """

    def __init__(self, channels: int, factor: int, hidden: int = 64) -> None:
        super().__init__()
        self.factor = check_integer(factor, "factor")
        self.mask = nn.Sequential(nn.Conv2d(channels, hidden, 3, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(hidden, 9 * self.factor**2, 1))
        nn.init.zeros_(self.mask[-1].weight)
        nn.init.zeros_(self.mask[-1].bias)

    def forward(self, disparity: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        # the logits' scale matters to the softmax: RAFT-Stereo's 0.25 keeps early masks soft
        if not torch.is_grad_enabled() or not any(t.requires_grad for t in (features, disparity, self.mask[0].weight)):
            # inference: the narrow hidden map goes to the planar layout, not the 9 f^2-channel mask
            mask = self.mask[2](self.mask[1](self.mask[0](features)).contiguous())
            # inference: the scale is applied inside the softmax (one pass over the mask less)
            check_shape(disparity, "disparity", "B,C,H,W")
            if mask.shape != (disparity.shape[0], 9 * self.factor**2, *disparity.shape[-2:]):
                return convex_upsample(disparity, 0.25 * mask, self.factor) * self.factor  # its error message
            return _convex_upsample_planes(disparity, mask, self.factor, 0.25, inplace=True).mul_(self.factor)
        return convex_upsample(disparity, 0.25 * self.mask(features), self.factor) * self.factor

    def extra_repr(self) -> str:
        return f"factor={self.factor}"
