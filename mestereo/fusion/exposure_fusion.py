"""Mertens exposure fusion of images, matching ``cv2.createMergeMertens(...).process``."""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_shape, check_tensor
from mestereo.fusion.measures import grey, laplacian4, saturation, well_exposedness
from mestereo.fusion.parameters import PositiveScalar, check_real
from mestereo.fusion.pyramid import pyramid_blend
from mestereo.fusion.weights import combine_weights

# Mertens' well-exposedness width; OpenCV hard-codes 2 sigma^2 = 0.08.
MERTENS_SIGMA = 0.2


def _check_images(images: torch.Tensor) -> None:
    check_tensor(images, "images")
    check_shape(images, "images", "B,N,3,H,W")
    check_float(images, "images")
    check_range(images, "images")


def exposure_fusion_weights(
    images: torch.Tensor,
    contrast: float | torch.Tensor = 1.0,
    saturation_exp: float | torch.Tensor = 1.0,
    exposure: float | torch.Tensor = 1.0,
    sigma: float | torch.Tensor = MERTENS_SIGMA,
) -> torch.Tensor:
    """Mertens weights ``(B, N, 1, H, W)`` from an exposure stack ``(B, N, 3, H, W)`` in [0, 1].

    Contrast is ``|Laplacian|`` of the grey image (no median), saturation the RGB spread,
    well-exposedness the per-channel product; exponents of 0 skip their measure.
    """
    _check_images(images)
    measures, exponents = [], []
    if not _is_zero(contrast):
        measures.append(laplacian4(grey(images)).abs())
        exponents.append(contrast)
    if not _is_zero(saturation_exp):
        measures.append(saturation(images))
        exponents.append(saturation_exp)
    if not _is_zero(exposure):
        measures.append(well_exposedness(images, sigma, mode="channels"))
        exponents.append(exposure)
    if not measures:
        return torch.full_like(images[:, :, :1], 1.0 / images.shape[1])
    return combine_weights(measures, exponents)


def _is_zero(e: float | torch.Tensor) -> bool:
    return isinstance(e, (int, float)) and e == 0


def exposure_fusion(
    images: torch.Tensor,
    contrast: float | torch.Tensor = 1.0,
    saturation: float | torch.Tensor = 1.0,
    exposure: float | torch.Tensor = 1.0,
    sigma: float | torch.Tensor = MERTENS_SIGMA,
    levels: int | None = None,
) -> torch.Tensor:
    """Fuse an exposure stack ``(B, N, 3, H, W)`` in [0, 1] into one image ``(B, 3, H, W)`` (Mertens).

    Equals ``cv2.createMergeMertens(contrast, saturation, exposure).process`` (float32, no clipping:
    the result can leave [0, 1] slightly, as OpenCV's does).

    Example:
        >>> exposure_fusion(torch.rand(1, 3, 3, 32, 48)).shape
        torch.Size([1, 3, 32, 48])
    """
    weights = exposure_fusion_weights(images, contrast, saturation, exposure, sigma)
    return pyramid_blend(images, weights, levels)


class ExposureFusion(nn.Module):
    """Mertens exposure fusion: ``images (B, N, 3, H, W)`` in [0, 1] -> fused image ``(B, 3, H, W)``.

    The defaults are Mertens' (all three measures on). OpenCV's ``createMergeMertens()`` defaults to
    an exposure exponent of 0; pass ``exposure=0`` to match it.

    Args:
        contrast, saturation, exposure: weight exponents ``w_C``, ``w_S``, ``w_E`` (0 = off).
        sigma: well-exposedness width.
        levels: pyramid levels (default: as many as the image allows, as OpenCV).
        learnable: exponents and sigma become ``nn.Parameter`` s kept positive (see ``PositiveScalar``).

    Example:
        >>> fuse = ExposureFusion()
        >>> fuse(torch.rand(2, 3, 3, 40, 50)).shape
        torch.Size([2, 3, 40, 50])
    """

    def __init__(
        self,
        contrast: float = 1.0,
        saturation: float = 1.0,
        exposure: float = 1.0,
        sigma: float = MERTENS_SIGMA,
        levels: int | None = None,
        learnable: bool = False,
    ) -> None:
        super().__init__()
        if not check_real(sigma, "sigma") > 0:
            raise ValueError(f"sigma must be positive, got {sigma!r}")
        self.contrast = PositiveScalar(contrast, learnable, "contrast")
        self.saturation = PositiveScalar(saturation, learnable, "saturation")
        self.exposure = PositiveScalar(exposure, learnable, "exposure")
        self.sigma = PositiveScalar(sigma, learnable, "sigma")
        self.levels = levels

    def _exponent(self, p: PositiveScalar, dtype: torch.dtype) -> float | torch.Tensor:
        return 0.0 if p.is_off else p.exponent(dtype)

    def weights(self, images: torch.Tensor) -> torch.Tensor:
        """Normalised Mertens weights ``(B, N, 1, H, W)``."""
        dt = images.dtype
        return exposure_fusion_weights(
            images,
            self._exponent(self.contrast, dt),
            self._exponent(self.saturation, dt),
            self._exponent(self.exposure, dt),
            self.sigma().to(dt),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return pyramid_blend(images, self.weights(images), self.levels)
