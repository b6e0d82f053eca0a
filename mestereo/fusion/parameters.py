"""Fusion parameters that are either fixed (a buffer) or learnable (an ``nn.Parameter``), by one flag."""

from __future__ import annotations

import math
import numbers

import torch
from torch import nn


def check_real(value: object, name: str) -> float:
    """``value`` as a float, or a ``TypeError`` naming ``name`` when it is not a real number (a string
    from the command line, ``None``, a bool).

    Example:
        >>> check_real(0.2, "sigma")
        0.2
        >>> check_real("abc", "sigma")
        Traceback (most recent call last):
          ...
        TypeError: sigma must be a real number, got str 'abc'
    """
    if isinstance(value, torch.Tensor) and value.numel() == 1:
        return float(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    return float(value)


class PositiveScalar(nn.Module):
    """A scalar ``>= 0`` stored as its logarithm: ``value = exp(raw)``, so gradient steps keep it positive.

    Fixed and learnable forms store and compute the same thing (a buffer or a parameter ``raw``), so
    modules built with the same values give bit-identical outputs. A value of exactly 0 means *off*:
    it is structural, stays 0 in both forms and lets callers skip the work it would weight. Off is stored
    as ``raw = -inf`` (``exp(-inf) = 0``), so a state dict says which measures are off, and loading the state
    of a module with other measures on or off is refused (it would give a module that matches neither).

    Example:
        >>> p = PositiveScalar(0.5, learnable=True)
        >>> round(p().item(), 6), p.is_off
        (0.5, False)
    """

    def __init__(self, value: float, learnable: bool = False, name: str = "value") -> None:
        super().__init__()
        value = check_real(value, name)
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        self.name = name
        self.is_off = value == 0.0
        self.learnable = bool(learnable) and not self.is_off
        raw = torch.tensor(-math.inf if self.is_off else math.log(value))
        if self.learnable:
            self.raw = nn.Parameter(raw)
        else:
            self.register_buffer("raw", raw)

    def forward(self) -> torch.Tensor:
        if self.is_off:
            return torch.zeros_like(self.raw)
        return self.raw.exp()

    def _load_from_state_dict(self, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                              error_msgs) -> None:
        incoming = state_dict.get(prefix + "raw")
        if isinstance(incoming, torch.Tensor) and incoming.numel() == 1:
            off = bool(torch.isneginf(incoming).item())
            if off != self.is_off:
                error_msgs.append(f"{prefix}raw: the state has {self.name} {'off' if off else 'on'}, this module has "
                                  f"it {'off' if self.is_off else 'on'}; build it with the same measures on and off")
                return
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                                      error_msgs)

    def exponent(self, dtype: torch.dtype) -> float | torch.Tensor:
        """The value for use as an exponent: the Python float 1.0 when fixed at exactly one (callers skip
        the power), else a tensor of ``dtype``. Traced graphs always get the tensor."""
        if not self.learnable and not torch.compiler.is_compiling() and self.raw.item() == 0.0:
            return 1.0
        return self().to(dtype)

    def extra_repr(self) -> str:
        return f"value={self().detach().item():.4g}, learnable={self.learnable}"
