"""Features of two views to a sharp disparity: cost volume, mode read-out, refinement, convex upsampling."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from mestereo.models.convex_upsample import ConvexUpsample
from mestereo.models.correlation import correlation_1d
from mestereo.models.cost_head import CostVolumeHead, soft_argmax
from mestereo.models.guidance import hint_peaks, pool_hints
from mestereo.models.matching_features import MatchingFeatures
from mestereo.models.refinement import LocalRefinement, WarpedRefinement


class MatchingHead(nn.Module):
    """Left and right images ``(B, 3, H, W)`` (H, W multiples of 4) and context features at 1/4 -> disparities.

    1. Features of both views at 1/2 and 1/4: :class:`~mestereo.models.matching_features.MatchingFeatures`
       (one extractor, or two with ``shared_weights=False``), or with ``features=None`` the ones
       :meth:`forward` is given (e.g. the Du2CNN encoders' own, which costs nothing more).
    2. A correlation volume at 1/4 over ``ceil(max_disparity / 4)`` candidates, of features normalised
       per image and channel (zero mean, unit variance: a score of 0 means unrelated, whatever the
       features' common offset) and scaled by a learned factor that starts at ``sqrt(C)`` (so that a
       match stands out of the softmax from the first step), aggregated by a
       :class:`~mestereo.models.cost_head.CostVolumeHead` and read out at its strongest mode.
    3. :class:`~mestereo.models.refinement.LocalRefinement` at 1/4 (lookups in the volume around the
       estimate), started from the context features.
    4. :class:`~mestereo.models.convex_upsample.ConvexUpsample` to 1/2, one
       :class:`~mestereo.models.refinement.WarpedRefinement` step on a ±2 px warped-feature cost, and
       a convex upsampling to full resolution.

    With ``guided=True`` the head takes sparse hints ``(B, 1, H, W)`` (pixels, NaN = none, e.g. a
    classical matcher's left-right-checked disparity): at 1/4 a Gaussian peak at each hint is added to
    the volume's scores with a learned gain (Guided Stereo Matching), the hints and their density
    enter every refinement, and at full resolution each hinted pixel moves towards its hint by a
    learned trust in [0, 1] (predicted at 1/2 from the warped-feature cost, so a hint that does not
    match the images can be overruled); ``hints=None`` means none anywhere.

    Returns a list of full-resolution disparities in pixels, coarsest first (the read-out and every
    refinement, bilinearly upsampled, for deep supervision), the last being the head's output. In
    training the list starts with the plain soft arg-max of the volume: the mode read-out passes
    gradients to three candidates only, and a volume whose best candidate is still wrong learns from
    every candidate through this one.

    Example:
        >>> head = MatchingHead(8, max_disparity=16, features={"channels": (8, 16)}).eval()  # its own extractor
        >>> outs = head(torch.rand(1, 3, 32, 48), torch.rand(1, 3, 32, 48), torch.rand(1, 8, 8, 12))
        >>> len(outs), outs[-1].shape
        (5, torch.Size([1, 1, 32, 48]))
    """

    def __init__(
        self,
        context_channels: int,
        max_disparity: int = 96,
        shared_weights: bool = True,
        features: Mapping[str, Any] | None = None,
        feature_channels: tuple[int, int] | None = None,
        cost: Mapping[str, Any] | None = None,
        refinement: Mapping[str, Any] | None = None,
        fine: Mapping[str, Any] | None = None,
        guided: bool = False,
        hint_width: float = 1.0,
    ) -> None:
        super().__init__()
        if not max_disparity >= 4:
            raise ValueError(f"max_disparity must be at least 4 pixels, got {max_disparity}")
        if (features is None) == (feature_channels is None):
            raise ValueError("give features (options of an own extractor) or feature_channels (the widths at 1/2 "
                             "and 1/4 of the features forward() is given), not both or neither")
        count = 0 if features is None else 1 if shared_weights else 2
        self.extractors = nn.ModuleList(MatchingFeatures(**dict(features)) for _ in range(count))
        half_channels, quarter_channels = self.extractors[0].out_channels if count else map(int, feature_channels)
        self.log_scale = nn.Parameter(torch.tensor(0.5 * math.log(quarter_channels)))
        self.candidates = math.ceil(max_disparity / 4)
        self.cost = CostVolumeHead(self.candidates, **{"readout": "mode", **dict(cost or {})})
        self.guided = bool(guided)
        hint_channels = 2 if self.guided else 0
        self.refine = LocalRefinement(context_channels, self.candidates, extra_channels=hint_channels,
                                      **dict(refinement or {}))
        self.to_half = ConvexUpsample(context_channels, 2, hidden=context_channels)
        fine = {"channels": 16, **dict(fine or {})}
        self.fine = WarpedRefinement(half_channels, extra_channels=hint_channels, scale=max_disparity / 2, **fine)
        self.to_full = ConvexUpsample(fine["channels"], 2, hidden=fine["channels"])
        if self.guided:
            self.hint_gain = nn.Parameter(torch.tensor(2.0))
            self.trust = nn.Conv2d(fine["channels"], 1, 3, padding=1)
            nn.init.zeros_(self.trust.weight)
            nn.init.zeros_(self.trust.bias)  # trust 0.5 at the start
        self.hint_width = float(hint_width)

    def forward(self, left: torch.Tensor, right: torch.Tensor, context: torch.Tensor,
                hints: torch.Tensor | None = None, features: list[torch.Tensor] | None = None,
                estimates: bool = True) -> list[torch.Tensor]:
        """``features``: ``[(left 1/2, right 1/2), (left 1/4, right 1/4)]`` when the head has no extractor;
        ``estimates=False``: the output alone, ``[full]`` (the coarser estimates are not upsampled)."""
        if hints is not None and not self.guided:
            raise ValueError("hints given to a matching head built with guided=False")
        if (features is None) != bool(len(self.extractors)):
            raise ValueError("features must be given exactly when the head has no extractor of its own")
        if features is not None:
            (half_l, half_r), (quarter_l, quarter_r) = features
        elif len(self.extractors) == 1:
            both = self.extractors[0](torch.cat([left, right]))
            (half_l, half_r), (quarter_l, quarter_r) = (f.chunk(2) for f in both)
        else:
            half_l, quarter_l = self.extractors[0](left)
            half_r, quarter_r = self.extractors[1](right)
        half_l, half_r, quarter_l, quarter_r = (_instance_norm(f) for f in (half_l, half_r, quarter_l, quarter_r))
        volume = correlation_1d(quarter_l, quarter_r, self.candidates) * self.log_scale.exp()
        logits = self.cost.logits(volume)
        extra_quarter = extra_half = None
        if self.guided:
            if hints is None:
                hints = torch.full_like(left[:, :1], float("nan"))
            hint4, valid4 = pool_hints(hints, 4)
            logits = logits + self.hint_gain * hint_peaks(self.candidates, hint4, valid4, self.hint_width)
            extra_quarter = torch.cat([hint4 / self.candidates, valid4], dim=1)
            hint2, valid2 = pool_hints(hints, 2)
            extra_half = torch.cat([hint2 / (2 * self.candidates), valid2], dim=1)
        coarse = self.cost.read(logits)
        steps, hidden = self.refine(logits, coarse, context, extra_quarter)
        half, features = self.fine(half_l, half_r, self.to_half(steps[-1], hidden), extra_half)
        full = self.to_full(half, features)
        if self.guided:
            trust = torch.sigmoid(F.interpolate(self.trust(features), scale_factor=2.0, mode="bilinear",
                                                align_corners=False))
            full = torch.where(torch.isfinite(hints), full + trust * (hints.nan_to_num(0.0) - full), full)
        if not estimates:
            return [full]
        size = full.shape[-2:]
        coarser = [soft_argmax(logits), coarse, *steps] if self.training else [coarse, *steps]
        upsampled = [4 * F.interpolate(d, size=size, mode="bilinear", align_corners=False) for d in coarser]
        return [*upsampled, full]


def _instance_norm(x: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """``F.instance_norm(x)`` (zero mean, unit variance per image and channel); in inference computed so that a
    channels-last ``x`` stays channels-last (what the correlation and the convolutions after it run fastest on)."""
    if torch.is_grad_enabled() and x.requires_grad:
        return F.instance_norm(x, eps=eps)
    b, c, h, w = x.shape
    if x.is_contiguous(memory_format=torch.channels_last) and not x.is_contiguous():
        # the pixels as rows of contiguous channels, (B, H*W, C): the mean is a sum along rows and the variance the
        # diagonal of the centred Gram matrix, a matrix product (both several times faster than a strided var_mean)
        rows = x.permute(0, 2, 3, 1).reshape(b, h * w, c)
        centred = rows - rows.sum(1, keepdim=True).div_(h * w)
        var = torch.bmm(centred.transpose(1, 2), centred).diagonal(dim1=1, dim2=2).unsqueeze(1).div_(h * w)
        return centred.mul_(torch.rsqrt(var + eps)).view(b, h, w, c).permute(0, 3, 1, 2)
    var, mean = torch.var_mean(x, dim=(-2, -1), unbiased=False, keepdim=True)
    return (x - mean).mul_(torch.rsqrt(var + eps))
