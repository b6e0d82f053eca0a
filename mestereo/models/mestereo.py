"""MEStereo-Du2CNN: Du2CNN on every exposure of a multi-exposure stereo stack, then disparity fusion."""

from __future__ import annotations

from typing import Any

from torch import nn

from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.models.du2cnn import Du2CNN
from mestereo.models.pretrained import pretrained_du2cnn
from mestereo.pipeline import StereoFusionPipeline


class MEStereoDu2CNN(StereoFusionPipeline):
    """Stack ``(B, N, 2, 3, H, W)`` in [0, 1] -> fused disparity ``(B, 1, H, W)`` in pixels.

    The pipeline of :class:`~mestereo.StereoFusionPipeline` with the learned backend: the N
    exposures run as one batch through :class:`~mestereo.Du2CNN`, then a
    :class:`~mestereo.DisparityFusion` (fixed or learnable) blends the N disparity maps, weighted on
    the left images, so training can go end to end through the fusion.
    ``forward(stack, return_intermediates=True)`` returns ``{"disparity", "disparities", "weights"}``.

    Args:
        du2cnn: the per-exposure network; built from ``du2cnn_kwargs`` when omitted.
        fusion: the disparity fusion (default: ``DisparityFusion()``, the paper's fixed weights).
        **du2cnn_kwargs: arguments of :class:`~mestereo.Du2CNN` when ``du2cnn`` is omitted.

    Example:
        >>> import torch
        >>> from mestereo import DisparityFusion, MonoDepthClues
        >>> model = MEStereoDu2CNN(
        ...     fusion=DisparityFusion(learnable=True),
        ...     mono=MonoDepthClues("resnet18", width=16, features=16, head_channels=8),
        ...     encoder={"widths": [8, 16, 24, 32, 48], "depths": [1, 1, 1, 1, 1],
        ...              "kernels": [3, 3, 3, 3, 3], "strides": [1, 2, 2, 2, 2], "expansions": [1, 2, 2, 2, 2]},
        ...     decoder={"channels": 32},
        ... )
        >>> model(torch.rand(1, 3, 2, 3, 40, 52)).shape
        torch.Size([1, 1, 40, 52])
    """

    def __init__(self, du2cnn: Du2CNN | None = None, fusion: nn.Module | None = None, **du2cnn_kwargs: Any) -> None:
        if du2cnn is not None and du2cnn_kwargs:
            raise TypeError(f"pass either du2cnn or Du2CNN arguments, not both (got {sorted(du2cnn_kwargs)})")
        if du2cnn is None:
            du2cnn = Du2CNN(**du2cnn_kwargs)
        if fusion is None:
            fusion = DisparityFusion()
        super().__init__(du2cnn, fusion)

    @classmethod
    def pretrained(
        cls,
        fusion: nn.Module | None = None,
        weights: str | None = None,
        scale: float | None = None,
        width: int | None = None,
    ) -> MEStereoDu2CNN:
        """The model with the shipped (or a given run's) trained weights, in eval mode.

        See :func:`mestereo.models.pretrained.pretrained_du2cnn` for ``weights``, ``scale`` and ``width``.

        Example:
            >>> import torch
            >>> MEStereoDu2CNN.pretrained()(torch.rand(1, 3, 2, 3, 48, 64)).shape
            torch.Size([1, 1, 48, 64])
        """
        return cls(du2cnn=pretrained_du2cnn(weights, scale, width), fusion=fusion).eval()

    @property
    def du2cnn(self) -> Du2CNN:
        """The per-exposure stereo network (the pipeline's backend)."""
        return self.backend
