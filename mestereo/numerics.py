"""Elementwise functions that stay on the fast path of PyTorch's vectorised CPU kernels.

PyTorch's vectorised CPU ``exp`` leaves its fast path for every argument whose result would be a
subnormal number or 0 (below ``log(finfo.tiny)``, about -87.3 in float32, or -inf): on a map where
many pixels are that far out, such as ``exp(-e^2 / 2 tau^2)`` of left-right errors of tens of pixels,
it takes 30-40 times as long as on moderate arguments (2-core x86-64, PyTorch 2.13; ``docs/speed.md``).

:func:`lower_median` is the median of a few maps element by element, as minimum / maximum passes: PyTorch's
``nanmedian`` over a dimension of a few elements takes several times as long.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch


def exp_floored(x: torch.Tensor) -> torch.Tensor:
    """``torch.exp(x)`` with arguments below ``log(finfo(dtype).tiny) + 1`` raised to that floor.

    Where the exact result is below ``e * finfo.tiny`` (3.2e-38 in float32; subnormal numbers and 0
    among them) this gives ``e * finfo.tiny`` instead, so the two differ by at most that; every other
    value is ``torch.exp``'s. NaN stays NaN. The gradient below the floor is 0 (the exact one is below
    ``e * finfo.tiny`` there). The floor keeps one unit of margin because arguments right at
    ``log(tiny)`` already leave the fast path.

    Args:
        x: floating-point tensor of any shape.

    Returns:
        a tensor of ``x``'s shape and dtype.

    Example:
        >>> exp_floored(torch.tensor([0.0, -1.0, -1000.0, -float("inf")]))
        tensor([1.0000e+00, 3.6788e-01, 3.1953e-38, 3.1953e-38])
    """
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"x must be a torch.Tensor, got {type(x).__name__}")
    if not x.is_floating_point():
        raise TypeError(f"x must be a floating-point tensor, got dtype {x.dtype}")
    return torch.exp(x.clamp_min(math.log(torch.finfo(x.dtype).tiny) + 1.0))


def lower_median(values: Sequence[torch.Tensor]) -> torch.Tensor:
    """The lower median of the finite ones of a few equally shaped tensors, element by element; NaN where none is.

    What ``torch.stack(values).nanmedian(0)`` gives when the values are finite or NaN (of an even count, the
    smaller middle one), without its cost on a dimension of a few elements: an odd-even transposition sort of
    the list (``len(values)`` rounds of minimum / maximum of neighbours, anything not finite sorted last), then
    the pick of the middle of each element's finite values. An infinite value counts as missing, like a NaN.

    Args:
        values: one or more tensors of the same shape and floating dtype (a few: the sort costs
            ``len(values) ** 2 / 2`` passes).

    Returns:
        a tensor of that shape and dtype.

    Example:
        >>> nan = float("nan")
        >>> lower_median([torch.tensor([3.0, nan, nan]), torch.tensor([1.0, 5.0, nan]),
        ...               torch.tensor([2.0, 4.0, nan])]).tolist()
        [2.0, 4.0, nan]
    """
    if isinstance(values, torch.Tensor) or len(values) == 0:
        raise TypeError("values must be a non-empty sequence of tensors")
    for v in values:
        if not isinstance(v, torch.Tensor) or not v.is_floating_point():
            raise TypeError(f"values must be floating-point tensors, got {type(v).__name__} "
                            f"{getattr(v, 'dtype', '')}".rstrip())
    shape, dtype = values[0].shape, values[0].dtype
    for v in values:
        if v.shape != shape or v.dtype != dtype:
            raise ValueError(f"values must share one shape and dtype: {tuple(shape)} {dtype} and "
                             f"{tuple(v.shape)} {v.dtype}")
    finite = [v.isfinite() for v in values]
    count = finite[0].to(torch.int16)
    for f in finite[1:]:
        count = count.add_(f)
    order = [torch.where(f, v, math.inf) for f, v in zip(finite, values, strict=True)]
    n = len(order)
    for step in range(n):
        for i in range(step % 2, n - 1, 2):
            order[i], order[i + 1] = torch.minimum(order[i], order[i + 1]), torch.maximum(order[i], order[i + 1])
    # the k-th smallest finite value, k = (count - 1) // 2: at most the middle of the list
    pick = (count - 1).clamp_(min=0).div_(2, rounding_mode="floor")
    median = order[0]
    for k in range(1, (n + 1) // 2):
        median = torch.where(pick == k, order[k], median)
    return median.masked_fill(count == 0, math.nan)
