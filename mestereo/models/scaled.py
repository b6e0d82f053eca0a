"""Run a stereo network at a lower resolution than its input: :class:`ScaledStereo`."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_integer
from mestereo.fusion.parameters import check_real
from mestereo.models.du2cnn import check_pair
from mestereo.stereo.sgbm import auto_num_disparities


class ScaledStereo(nn.Module):
    """Run a stereo network at a lower resolution than the input and bring its disparity back.

    Pair ``(B, 2, 3, H, W)`` -> disparity ``(B, 1, H, W)``: both views resized (bilinear, antialiased)
    to ``scale`` times the input size, or to ``width`` pixels wide (aspect kept; never enlarged), the
    network's disparity resized back and multiplied by the width ratio (pixels of the input). A
    network trained on small images matches disparities of the size it saw; this keeps a large input
    in that range (and is faster). ``scale=1`` and no ``width`` run the network as it is.

    Args:
        net: the stereo network, pair ``(B, 2, 3, h, w)`` -> disparity ``(B, 1, h, w)`` in pixels.
        scale: the size it runs at, relative to the input, in (0, 1].
        width: the width in pixels it runs at instead (inputs that are narrower run as they are).
        reach: the largest disparity (px) the network matches, for a network with a fixed range: each input
            is taken to hold disparities up to SGBM's default range for its width
            (:func:`~mestereo.stereo.sgbm.auto_num_disparities`, ``W / 8`` rounded up to 16) and runs at
            ``reach / range`` of its size (times ``scale``) where that range is larger, as it is otherwise.

    Raises:
        TypeError: ``net`` is not a module, ``scale`` not a real number.
        ValueError: ``scale`` outside (0, 1], ``width`` not a positive integer, a pair of the wrong shape.

    Example:
        >>> class Shift(nn.Module):
        ...     def forward(self, pair):
        ...         return pair.new_full((pair.shape[0], 1, *pair.shape[-2:]), 5.0)
        >>> ScaledStereo(Shift(), 0.5)(torch.rand(1, 2, 3, 20, 30))[0, 0, 0, 0]
        tensor(10.)
        >>> ScaledStereo(Shift(), width=10)(torch.rand(1, 2, 3, 20, 30))[0, 0, 0, 0]
        tensor(15.)
        >>> ScaledStereo(Shift(), reach=96)(torch.rand(1, 2, 3, 8, 1536))[0, 0, 0, 0]  # range 192 px: half size
        tensor(10.)
    """

    def __init__(self, net: nn.Module, scale: float = 1.0, width: int | None = None,
                 reach: float | None = None) -> None:
        super().__init__()
        if not isinstance(net, nn.Module):
            raise TypeError(f"net must be an nn.Module (pair -> disparity), got {type(net).__name__}")
        if not 0 < check_real(scale, "scale") <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self.net = net
        self.scale = float(scale)
        self.width = None if width is None else check_integer(width, "width")
        if reach is not None and not check_real(reach, "reach") > 0:
            raise ValueError(f"reach must be a positive number of pixels, got {reach!r}")
        self.reach = None if reach is None else float(reach)

    def forward(self, pair: torch.Tensor) -> torch.Tensor:
        check_pair(pair)
        b, v, c, h, w = pair.shape
        scale = self.scale if self.width is None else min(1.0, self.width / w)
        if self.reach is not None:
            scale *= min(1.0, self.reach / auto_num_disparities(w))
        if scale == 1:
            return self.net(pair)
        size = (max(1, round(h * scale)), max(1, round(w * scale)))
        small = F.interpolate(pair.flatten(0, 1), size=size, mode="bilinear", antialias=True, align_corners=False)
        disparity = self.net(small.clamp(0, 1).unflatten(0, (b, v)))
        back = F.interpolate(disparity, size=(h, w), mode="bilinear", align_corners=False)
        return back * (w / size[1])
