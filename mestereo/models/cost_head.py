"""A coarse disparity from a correlation cost volume: aggregate the costs, then a soft arg-max over candidates."""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_integer, check_shape, check_tensor
from mestereo.models.cost_volume import CostVolume
from mestereo.models.mbconv import ConvBNAct


def soft_argmax(logits: torch.Tensor) -> torch.Tensor:
    """Expected candidate index under ``softmax(logits)`` over dim 1: ``(B, D, H, W)`` -> ``(B, 1, H, W)``.

    A differentiable arg-max: a sharp peak at candidate ``d`` gives ``d``; a flat volume gives the
    middle, ``(D - 1) / 2``.

    Example:
        >>> logits = torch.full((1, 5, 1, 1), -50.0)
        >>> logits[0, 3] = 50.0
        >>> soft_argmax(logits).flatten()
        tensor([3.])
    """
    check_tensor(logits, "logits")
    check_shape(logits, "logits", "B,D,H,W")
    check_float(logits, "logits")
    candidates = torch.arange(logits.shape[1], device=logits.device, dtype=logits.dtype).view(1, -1, 1, 1)
    return (logits.softmax(dim=1) * candidates).sum(dim=1, keepdim=True)


def mode_soft_argmax(logits: torch.Tensor, radius: int = 1) -> torch.Tensor:
    """Soft arg-max over the ``2 * radius + 1`` candidates around the best: ``(B, D, H, W)`` -> ``(B, 1, H, W)``.

    At a depth edge the volume has two peaks; the plain :func:`soft_argmax` lands between them (the
    blob of a cheap network), this one seeks the stronger mode and stays sub-pixel around it (the
    read-out CoEx uses, with a window instead of the top-k so two distant peaks are never averaged).

    Example:
        >>> logits = torch.full((1, 8, 1, 1), -20.0)
        >>> logits[0, 1], logits[0, 6] = 5.0, 4.0  # two surfaces: the plain soft arg-max blends them
        >>> round(float(soft_argmax(logits)), 2), round(float(mode_soft_argmax(logits)), 2)
        (2.34, 1.0)
    """
    check_tensor(logits, "logits")
    check_shape(logits, "logits", "B,D,H,W")
    check_float(logits, "logits")
    radius = check_integer(radius, "radius", minimum=0)
    candidates = torch.arange(logits.shape[1], device=logits.device, dtype=logits.dtype).view(1, -1, 1, 1)
    best = logits.detach().argmax(dim=1, keepdim=True)
    window = (candidates - best).abs() <= radius
    weights = logits.masked_fill(~window, float("-inf")).softmax(dim=1)
    return (weights * candidates).sum(dim=1, keepdim=True)


READOUTS = {"soft": soft_argmax, "mode": mode_soft_argmax}


class CostVolumeHead(nn.Module):
    """:class:`~mestereo.models.cost_volume.CostVolume` ``(B, D, H, W)`` -> disparity ``(B, 1, H, W)`` in input pixels.

    A few 3x3 convolutions aggregate the matching scores over each pixel's neighbourhood (a single
    pixel's scores are ambiguous in flat or repetitive texture) and are added to the raw scores;
    :func:`soft_argmax` (``readout="soft"``) or :func:`mode_soft_argmax` (``"mode"``) over the ``D``
    candidates gives the disparity in candidate steps, which the volume's ``spacing`` turns into input
    pixels (on the volume's grid, ``H x W``; :class:`~mestereo.Du2CNN` refines it in the decoder).
    :meth:`logits` and :meth:`read` are the two halves on bare scores, in candidate steps, for a
    caller that changes the scores in between (:class:`~mestereo.models.matching_head.MatchingHead`).

    Args:
        candidates: ``D``, the number of candidate disparities of the volume.
        channels: width of the aggregation convolutions.
        layers: number of 3x3 convolutions before the one back to ``D`` scores (>= 0).
        readout: ``"soft"`` (every candidate) or ``"mode"`` (a window of ``radius`` around the best).
        radius: half-width of the ``"mode"`` window.

    Example:
        >>> volume = CostVolume(torch.rand(2, 12, 6, 10), spacing=4.0, level=1)
        >>> CostVolumeHead(12)(volume).shape
        torch.Size([2, 1, 6, 10])
    """

    def __init__(self, candidates: int, channels: int = 32, layers: int = 2, readout: str = "soft",
                 radius: int = 1) -> None:
        super().__init__()
        if candidates < 1 or channels < 1 or layers < 0:
            raise ValueError(f"need candidates >= 1, channels >= 1, layers >= 0; got {candidates}, {channels}, "
                             f"{layers}")
        if readout not in READOUTS:
            raise ValueError(f"readout must be one of {sorted(READOUTS)}, got {readout!r}")
        self.readout, self.radius = readout, int(radius)
        blocks, width = [], candidates
        for _ in range(layers):
            blocks.append(ConvBNAct(width, channels, 3))
            width = channels
        self.aggregate = nn.Sequential(*blocks)
        self.scores = nn.Conv2d(width, candidates, 3, padding=1)
        # Start from the raw correlation: the aggregation adds nothing until it has learned something.
        nn.init.zeros_(self.scores.weight)
        nn.init.zeros_(self.scores.bias)
        self.candidates = int(candidates)

    def forward(self, volume: CostVolume) -> torch.Tensor:
        if not isinstance(volume, CostVolume):
            raise TypeError(f"volume must be a CostVolume (scores with their spacing), got {type(volume).__name__}")
        return self.read(self.logits(volume.values)) * volume.spacing

    def logits(self, cost: torch.Tensor) -> torch.Tensor:
        """The aggregated scores ``(B, D, H, W)``: the raw costs plus what the convolutions add."""
        if cost.ndim != 4 or cost.shape[1] != self.candidates:
            raise ValueError(f"cost must have shape (B, {self.candidates}, H, W), got {tuple(cost.shape)}")
        return cost + self.scores(self.aggregate(cost))

    def read(self, logits: torch.Tensor) -> torch.Tensor:
        """The disparity (candidate steps) of aggregated scores, by this head's read-out."""
        if self.readout == "soft":
            return soft_argmax(logits)
        return mode_soft_argmax(logits, self.radius)
