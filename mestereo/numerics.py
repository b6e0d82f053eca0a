"""Elementwise functions that stay on the fast path of PyTorch's vectorised CPU kernels.

PyTorch's vectorised CPU ``exp`` leaves its fast path for every argument whose result would be a
subnormal number or 0 (below ``log(finfo.tiny)``, about -87.3 in float32, or -inf): on a map where
many pixels are that far out, such as ``exp(-e^2 / 2 tau^2)`` of left-right errors of tens of pixels,
it takes 30-40 times as long as on moderate arguments (2-core x86-64, PyTorch 2.13; ``docs/speed.md``).
"""

from __future__ import annotations

import math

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
