"""Two EfficientNet-style encoders, one per view, whose features are multiplied element-wise at every resolution."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from mestereo._checks import check_float, check_same_sizes, check_shape, check_tensor
from mestereo.models.correlation import Correlation1D
from mestereo.models.cost_volume import CostVolume
from mestereo.models.mbconv import ConvBNAct, FusedMBConv, MBConv

# EfficientNet-B0 (Tan & Le 2019, table 1): stages 2-8 as (width, depth, kernel, stride, expansion).
B0_WIDTHS = (16, 24, 40, 80, 112, 192, 320)
B0_DEPTHS = (1, 2, 2, 3, 3, 4, 1)
B0_KERNELS = (3, 3, 5, 3, 5, 5, 3)
B0_STRIDES = (1, 2, 2, 2, 1, 2, 1)
B0_EXPANSIONS = (1, 6, 6, 6, 6, 6, 6)


class MBConvEncoder(nn.Module):
    """A stride-2 3x3 stem and stages of :class:`~mestereo.models.mbconv.MBConv` blocks.

    Returns the last feature map at each resolution, from 1/2 down to ``1/reduction`` of the input
    (for B0: 16, 24, 40, 112 and 320 channels at 1/2 ... 1/32); the stem's output is the 1/2 map
    when the first stage has stride 2.

    Args:
        in_channels: channels of the input (1 for mono clues, 3 for RGB, 4 for both).
        stem_channels: output width of the stem.
        widths, depths, kernels, strides, expansions: one entry per stage (defaults: EfficientNet-B0).
        se_ratio: squeeze-and-excitation width relative to each block's input width (0: no SE).
        fused: per stage, :class:`~mestereo.models.mbconv.FusedMBConv` instead of ``MBConv``
            (EfficientNetV2's choice for early, high-resolution stages); default none.

    Example:
        >>> enc = MBConvEncoder(1)
        >>> [f.shape[1] for f in enc(torch.rand(1, 1, 64, 64))], enc.reduction
        ([16, 24, 40, 112, 320], 32)
    """

    def __init__(
        self,
        in_channels: int,
        stem_channels: int = 32,
        widths: Sequence[int] = B0_WIDTHS,
        depths: Sequence[int] = B0_DEPTHS,
        kernels: Sequence[int] = B0_KERNELS,
        strides: Sequence[int] = B0_STRIDES,
        expansions: Sequence[float] = B0_EXPANSIONS,
        se_ratio: float = 0.25,
        fused: Sequence[bool] | None = None,
    ) -> None:
        super().__init__()
        fused = (False,) * len(widths) if fused is None else tuple(bool(f) for f in fused)
        specs = [tuple(widths), tuple(depths), tuple(kernels), tuple(strides), tuple(expansions), fused]
        names = ("widths", "depths", "kernels", "strides", "expansions", "fused")
        if len({len(s) for s in specs}) != 1 or not specs[0]:
            lengths = dict(zip(names, map(len, specs), strict=True))
            raise ValueError(f"{', '.join(names)} must have one equal length, got {lengths}")
        if min(depths) < 1 or min(widths) < 1 or in_channels < 1 or stem_channels < 1:
            raise ValueError("in_channels, stem_channels, widths and depths must be positive")
        self.stem = ConvBNAct(in_channels, stem_channels, 3, stride=2)
        stages, c = [], stem_channels
        channels = []  # width entering each stage, then the last width: what each tap would return
        for width, depth, kernel, stride, expansion, is_fused in zip(*specs, strict=True):
            block = FusedMBConv if is_fused else MBConv
            channels.append(c)
            blocks = []
            for i in range(depth):
                blocks.append(block(c, width, kernel, stride if i == 0 else 1, expansion, se_ratio))
                c = width
            stages.append(nn.Sequential(*blocks))
        channels.append(c)
        self.stages = nn.Sequential(*stages)
        self.strides = tuple(int(s) for s in strides)
        # A feature map is returned at the end of each resolution: before every stride-2 stage, and at the end.
        self.out_channels = tuple(channels[i] for i, s in enumerate(self.strides) if s == 2) + (c,)
        self.reduction = 2 * 2 ** sum(s == 2 for s in self.strides)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem(x)
        features = []
        for stride, stage in zip(self.strides, self.stages, strict=True):
            if stride == 2:
                features.append(x)
            x = stage(x)
        features.append(x)
        return features


class DualEncoder(nn.Module):
    """Left and right :class:`MBConvEncoder`\\ s and their element-wise product at every resolution.

    With ``shared_weights=False`` (the paper) the two encoders are separate modules with their own
    weights (``encoders.0`` left, ``encoders.1`` right); with ``True`` there is one encoder,
    ``left is right``, run on both views (the siamese ablation).

    The product compares the views at the same pixel only; a disparity must then be inferred from
    the receptive fields. ``correlation_levels`` adds, at those resolutions, an explicit horizontal
    cost volume (:class:`~mestereo.models.correlation.Correlation1D`, candidates covering
    ``max_disparity`` pixels of the input) concatenated to the product: matching that a small
    network cannot learn from a few minutes of CPU training (an extension beyond the paper).
    :meth:`encode` also hands those volumes over on their own, each a
    :class:`~mestereo.models.cost_volume.CostVolume` that knows its candidates' spacing.

    Args:
        in_channels: channels of each view's input.
        shared_weights: one encoder for both views.
        correlation_levels: indices of the feature maps (0 = 1/2, 1 = 1/4, ...) that also get the
            correlation; empty (the default): the paper's product only.
        max_disparity: the disparity range, in input pixels, the correlation covers: at level ``i``
            ``ceil(max_disparity / 2**(i+1))`` candidates, ``2**(i+1)`` pixels apart from 0.
        **encoder_kwargs: the :class:`MBConvEncoder` layout.

    Shapes:
        ``left, right: (B, C, H, W)`` -> list of ``(B, out_channels[i], H / 2**(i+1), W / 2**(i+1))``, with
        ``C = in_channels``; both views float, of one shape.

    Example:
        >>> dual = DualEncoder(in_channels=1)
        >>> [f.shape[-1] for f in dual(torch.rand(2, 1, 64, 96), torch.rand(2, 1, 64, 96))]
        [48, 24, 12, 6, 3]
        >>> DualEncoder(in_channels=1, correlation_levels=[1], max_disparity=64).out_channels
        (16, 40, 40, 112, 320)
        >>> _, volumes = DualEncoder(in_channels=1, correlation_levels=[1], max_disparity=64).encode(
        ...     torch.rand(2, 1, 64, 96), torch.rand(2, 1, 64, 96))
        >>> volumes[1].values.shape, volumes[1].spacing
        (torch.Size([2, 16, 16, 24]), 4.0)
    """

    def __init__(self, in_channels: int = 1, shared_weights: bool = False, correlation_levels: Sequence[int] = (),
                 max_disparity: int = 96, **encoder_kwargs) -> None:
        super().__init__()
        count = 1 if shared_weights else 2
        self.encoders = nn.ModuleList(MBConvEncoder(in_channels, **encoder_kwargs) for _ in range(count))
        self.in_channels = int(in_channels)
        self.shared_weights = bool(shared_weights)
        self.reduction = self.left.reduction
        levels = len(self.left.out_channels)
        correlation_levels = tuple(sorted({int(i) for i in correlation_levels}))
        if any(not 0 <= i < levels for i in correlation_levels):
            raise ValueError(f"correlation_levels must index the {levels} feature maps (0 ... {levels - 1}), "
                             f"got {correlation_levels}")
        if correlation_levels and not max_disparity >= 1:
            raise ValueError(f"max_disparity must be at least 1 pixel, got {max_disparity}")
        self.correlations = nn.ModuleDict({
            str(i): Correlation1D(math.ceil(max_disparity / 2 ** (i + 1))) for i in correlation_levels})
        self.out_channels = tuple(c + (self.correlations[str(i)].max_disparity if str(i) in self.correlations else 0)
                                  for i, c in enumerate(self.left.out_channels))

    @property
    def left(self) -> MBConvEncoder:
        return self.encoders[0]

    @property
    def right(self) -> MBConvEncoder:
        return self.encoders[-1]

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> list[torch.Tensor]:
        return self.fuse(self.views(left, right))

    def encode(self, left: torch.Tensor, right: torch.Tensor) -> tuple[list[torch.Tensor], dict[int, CostVolume]]:
        """The fused features (as :meth:`forward`) and the cost volume of each correlation level, computed once."""
        pairs = self.views(left, right)
        volumes = self.volumes(pairs)
        return self.fuse(pairs, volumes), volumes

    def views(self, left: torch.Tensor, right: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Each view's features at every resolution: ``[(left, right), ...]``, shallowest first."""
        for name, x in (("left", left), ("right", right)):
            check_tensor(x, name)
            check_shape(x, name, "B,C,H,W", C=self.in_channels)
            check_float(x, name)
        # the product would broadcast a batch of 1 against B, or fail deep inside on other sizes
        check_same_sizes(left, "left", right, "right", (0, 2, 3))
        if self.shared_weights:
            # One encoder: run both views as one batch.
            return [f.chunk(2) for f in self.left(torch.cat([left, right]))]
        return list(zip(self.left(left), self.right(right)))

    def volumes(self, pairs: list[tuple[torch.Tensor, torch.Tensor]]) -> dict[int, CostVolume]:
        """The correlation of each configured level's pair of features, by level; level ``i`` is at
        ``1 / 2**(i+1)`` of the input, so its candidates are ``2**(i+1)`` input pixels apart."""
        volumes = {}
        for key, correlation in self.correlations.items():
            level = int(key)
            volumes[level] = CostVolume(correlation(*pairs[level]), spacing=float(2 ** (level + 1)), level=level)
        return volumes

    def fuse(self, pairs: list[tuple[torch.Tensor, torch.Tensor]],
             volumes: dict[int, CostVolume] | None = None) -> list[torch.Tensor]:
        """The product of each resolution's pair of features, its level's cost volume (``volumes``, computed
        from ``pairs`` when not given) concatenated after it where a correlation is configured."""
        volumes = self.volumes(pairs) if volumes is None else volumes
        fused = []
        for i, (f_l, f_r) in enumerate(pairs):
            product = f_l * f_r
            if str(i) in self.correlations:
                product = torch.cat([product, volumes[i].values], dim=1)
            fused.append(product)
        return fused
