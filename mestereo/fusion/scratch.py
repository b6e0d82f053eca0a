"""A scratch tensor kept between calls, so that a large output is not allocated afresh every time.

A tensor beyond glibc's largest heap block (32 MiB on 64-bit Linux) is a fresh memory mapping at every
allocation, and the kernel faults in and zeroes all its pages on first use: for the learned fusion's 58 MB
of features at 741x500 (3 exposures x 13 channels) that costs about as much as computing them. Reusing one
tensor per shape avoids it.
"""

from __future__ import annotations

import torch


class Scratch:
    """One reusable tensor: :meth:`get` returns it while the shape, dtype and device stay the same.

    Its contents are whatever the last user left: callers write every element. A copy (pickle,
    ``copy.deepcopy``) starts empty. Only for inference: a tensor written in place by one call and
    read by the autograd graph of an earlier call would corrupt that graph, so :meth:`get` gives
    ``None`` while gradients are recorded or a graph is traced (the caller then allocates).

    Example:
        >>> scratch = Scratch()
        >>> with torch.no_grad():
        ...     a, b = scratch.get((2, 3), torch.float32, "cpu"), scratch.get((2, 3), torch.float32, "cpu")
        >>> a is b, scratch.get((2, 3), torch.float32, "cpu") is None  # outside no_grad: none
        (True, True)
    """

    def __init__(self) -> None:
        self._tensor: torch.Tensor | None = None

    def get(self, shape: tuple[int, ...], dtype: torch.dtype, device: torch.device | str) -> torch.Tensor | None:
        """The kept tensor of this shape, dtype and device (a new one when they, or inference mode, change); ``None``
        under autograd or while compiling."""
        if torch.is_grad_enabled() or torch.compiler.is_compiling():
            return None
        t = self._tensor
        # a tensor made under inference mode may not be written outside it: a new one when the mode changes
        if (t is None or t.shape != tuple(shape) or t.dtype != dtype or t.device != torch.device(device)
                or t.is_inference() != torch.is_inference_mode_enabled()):
            self._tensor = t = torch.empty(shape, dtype=dtype, device=device)
        return t

    def clear(self) -> None:
        """Let the kept tensor go (its memory returns at once)."""
        self._tensor = None

    def __getstate__(self) -> dict:
        return {"_tensor": None}

    def __deepcopy__(self, memo: dict) -> Scratch:
        return Scratch()
