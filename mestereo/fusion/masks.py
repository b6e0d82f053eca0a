"""Validity masks of disparity maps (NaN = no match), computed in fewer passes than the plain torch calls.

On a CPU, ``torch.isfinite`` costs about three times one comparison and a boolean ``any`` over a
leading dimension about twenty times the same reduction of the mask's bytes (2-core x86-64, PyTorch
2.13; ``docs/speed.md``). These give the same masks; the fusion's hot paths call them.
"""

from __future__ import annotations

import torch

_INF = float("inf")


def finite(x: torch.Tensor) -> torch.Tensor:
    """``torch.isfinite(x)`` as one comparison: ``|x| < inf`` is false for NaN and for ±inf.

    Example:
        >>> finite(torch.tensor([1.0, float("nan"), float("inf"), -float("inf")])).tolist()
        [True, False, False, False]
    """
    if not x.is_floating_point():
        return torch.isfinite(x)
    return x.abs() < _INF


def any_over(mask: torch.Tensor, dim: int, keepdim: bool = False) -> torch.Tensor:
    """``mask.any(dim, keepdim)`` of a boolean mask, as the maximum of its bytes.

    Example:
        >>> any_over(torch.tensor([[True, False], [False, False]]), 0).tolist()
        [True, False]
    """
    if mask.dtype != torch.bool:
        raise TypeError(f"mask must be a bool tensor, got {mask.dtype}")
    if mask.numel() == 0 or torch.compiler.is_compiling():  # Inductor fuses ``any``; a bool/byte view breaks its C++
        return mask.any(dim, keepdim=keepdim)
    return mask.view(torch.uint8).amax(dim, keepdim=keepdim).view(torch.bool)


def all_true(mask: torch.Tensor) -> bool:
    """Whether a boolean mask holds no False: an eager shortcut, the minimum of its bytes; traced graphs, meta
    and empty tensors answer False, which sends them down the general (mask-aware) path.

    Example:
        >>> all_true(torch.tensor([True, True])), all_true(torch.tensor([True, False]))
        (True, False)
    """
    if torch.compiler.is_compiling() or mask.is_meta or mask.numel() == 0:
        return False
    return bool(mask.view(torch.uint8).amin())


def all_finite(x: torch.Tensor) -> bool:
    """Whether ``x`` has no NaN or inf: an eager shortcut, one reduction; traced graphs and meta tensors
    answer False, which sends them down the general (mask-aware) path.

    A non-finite value makes the sum non-finite, so a finite sum proves every value finite (an overflowing
    sum answers False: the general path, still right).

    Example:
        >>> all_finite(torch.ones(3)), all_finite(torch.tensor([1.0, float("nan")]))
        (True, False)
    """
    if torch.compiler.is_compiling() or x.is_meta:
        return False
    return bool(torch.isfinite(x.sum()))
