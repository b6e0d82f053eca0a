"""A cost volume with its units: matching scores over candidate disparities, and how far apart the candidates are."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mestereo._checks import check_float, check_integer, check_shape, check_tensor


@dataclass(frozen=True)
class CostVolume:
    """Scores ``values (B, D, H, W)`` of ``D`` candidate disparities at every pixel of one feature level.

    Channel ``d`` scores the disparity ``d * spacing`` input pixels (higher: a better match), so a
    read-out in candidate steps becomes input pixels by multiplying by ``spacing`` — what
    :class:`~mestereo.models.cost_head.CostVolumeHead` does. The volume travels with its units so that
    no consumer has to find it among other channels or know the resolution it was computed at.

    Args:
        values: the scores ``(B, D, H, W)``, floating point, ``D >= 1`` candidates.
        spacing: input pixels between neighbouring candidates (the level's reduction, e.g. 4 at 1/4), > 0.
        level: the feature level (0 = 1/2, 1 = 1/4, ...) the volume was computed at.

    Raises:
        TypeError: ``values`` is not a floating-point tensor.
        ValueError: ``values`` is not 4-D, ``spacing`` is not a finite positive number, or ``level`` is
            not a non-negative integer.

    Example:
        >>> volume = CostVolume(torch.zeros(2, 12, 16, 24), spacing=4.0, level=1)
        >>> volume.candidates, volume.spacing * (volume.candidates - 1)  # the farthest candidate, in input pixels
        (12, 44.0)
    """

    values: torch.Tensor
    spacing: float
    level: int

    def __post_init__(self) -> None:
        check_tensor(self.values, "values")
        check_shape(self.values, "values", "B,D,H,W")
        check_float(self.values, "values")
        spacing = self.spacing
        number = isinstance(spacing, (int, float)) and not isinstance(spacing, bool)
        if not (number and math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be a finite positive number of input pixels, got {spacing!r}")
        check_integer(self.level, "level", minimum=0)

    @property
    def candidates(self) -> int:
        """``D``, the number of candidate disparities."""
        return self.values.shape[1]

