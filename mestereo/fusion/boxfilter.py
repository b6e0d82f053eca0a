"""Box filters as separable running sums: the 7x7 windows of the confidence measures without a convolution.

A ``k x k`` box is a sum of ``k`` rows followed by a sum of ``k`` columns. Each 1-D sum is built from
window sums of doubling length (``s_2 = x_i + x_{i+1}``, ``s_4 = s_2_i + s_2_{i+2}``, ...), then the
binary digits of ``k`` are added together: a 7-wide sum is ``s_4 + s_2 + s_1`` at their offsets,
four passes instead of seven, and every value is still a direct sum of ``k`` terms (no running
``cumsum``, whose differences lose the precision of small values next to a large total). On a CPU
this is several times faster than ``kornia.filters.box_blur`` (a dense ``k x k`` convolution),
and equal to it up to float rounding.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_float, check_tensor
from mestereo.fusion.pyramid import _pad_reflect101

BORDERS = ("reflect", "replicate", "constant")


def _window_sum(x: torch.Tensor, k: int, dim: int) -> torch.Tensor:
    """Sums of ``k`` consecutive values along ``dim``: length ``L`` in, ``L - k + 1`` out."""
    out_len = x.shape[dim] - k + 1
    total: torch.Tensor | None = None
    offset = 0
    span, s = 1, x
    while True:
        if k & span:
            piece = s.narrow(dim, offset, out_len)
            total = piece.clone() if total is None else total.add_(piece)
            offset += span
        if 2 * span > k:
            break
        n = s.shape[dim] - span
        s = torch.add(s.narrow(dim, 0, n), s.narrow(dim, span, n))
        span *= 2
    assert total is not None
    return total


def _pad(x: torch.Tensor, r: int, border: str) -> torch.Tensor:
    if r == 0:
        return x
    if border == "reflect":
        return _pad_reflect101(x, r)
    if border == "replicate":
        return F.pad(x, (r, r, r, r), mode="replicate")
    return F.pad(x, (r, r, r, r), mode="constant", value=0.0)


def _check_box(x: torch.Tensor, window: int, border: str) -> None:
    check_tensor(x, "input")
    check_float(x, "input")
    if x.ndim < 2:
        raise ValueError(f"input must have shape (..., H, W), got {tuple(x.shape)}")
    if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd integer, got {window!r}")
    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")


def box_sum(x: torch.Tensor, window: int, border: str = "reflect") -> torch.Tensor:
    """Sum over a ``window x window`` box centred on each pixel of ``(..., H, W)``.

    Args:
        x: maps ``(..., H, W)``, floating point.
        window: odd box size.
        border: ``"reflect"`` (reflect-101, OpenCV's default and Kornia's ``"reflect"``),
            ``"replicate"`` or ``"constant"`` (zeros).

    Returns:
        a tensor of the input's shape.

    Example:
        >>> box_sum(torch.ones(1, 1, 4, 5), 3)[0, 0]
        tensor([[9., 9., 9., 9., 9.],
                [9., 9., 9., 9., 9.],
                [9., 9., 9., 9., 9.],
                [9., 9., 9., 9., 9.]])
    """
    _check_box(x, window, border)
    if window == 1:
        return x.clone()
    lead, (h, w) = x.shape[:-2], x.shape[-2:]
    flat = x.reshape(-1, 1, h, w)
    p = _pad(flat, window // 2, border)
    out = _window_sum(_window_sum(p, window, -2), window, -1)
    return out.reshape(*lead, h, w)


def box_mean(x: torch.Tensor, window: int, border: str = "reflect") -> torch.Tensor:
    """Mean over a ``window x window`` box: :func:`box_sum` divided by ``window^2``.

    Equal (up to float rounding) to ``kornia.filters.box_blur(x, window, border_type=border)`` and to
    ``cv2.blur(x, (window, window), borderType=...)`` with the matching border.

    Example:
        >>> x = torch.arange(9.0).view(1, 1, 3, 3)
        >>> box_mean(x, 3, "replicate")[0, 0, 1, 1]
        tensor(4.)
    """
    out = box_sum(x, window, border)
    return out.div_(float(window * window))


class BoxMean(nn.Module):
    """Module form of :func:`box_mean`.

    Example:
        >>> BoxMean(7)(torch.rand(2, 3, 1, 16, 16)).shape
        torch.Size([2, 3, 1, 16, 16])
    """

    def __init__(self, window: int = 7, border: str = "reflect") -> None:
        super().__init__()
        _check_box(torch.zeros(1, 1), window, border)
        self.window, self.border = window, border

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return box_mean(x, self.window, self.border)


__all__ = ["BoxMean", "box_mean", "box_sum"]
