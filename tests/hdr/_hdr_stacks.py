"""Shared helpers: stacks as OpenCV takes them (lists of HWC uint8) and as ours do."""

import numpy as np
import torch

from mestereo.image import to_unit_float


def random_stack(h, w, n, seed, saturate=True):
    """A bracket of a random scene through a gamma curve: (list of HWC uint8, times float32)."""
    rng = np.random.default_rng(seed)
    scene = rng.random((h, w, 3))
    times = np.array([2.0 ** (k - n // 2) for k in range(n)], np.float32)
    top = 1.0 if saturate else 0.99
    stack = [np.round(255 * np.clip(scene * t, 0, top) ** (1 / 2.2)).astype(np.uint8) for t in times]
    return stack, times


def as_levels(stack):
    """(N, 3, H, W) uint8 tensor."""
    return torch.from_numpy(np.stack(stack)).permute(0, 3, 1, 2).contiguous()


def as_unit(stack):
    """(1, N, 3, H, W) float32, OpenCV's uint8 -> float conversion."""
    return to_unit_float(as_levels(stack))[None]
