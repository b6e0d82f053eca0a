"""Fusion of per-exposure disparity maps (section III-B of the paper)."""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_same_sizes, check_shape, check_tensor
from mestereo.fusion.confidence import check_response, lr_consistency, signal_to_noise, valid_density
from mestereo.fusion.holes import FillGuide, fill_across_exposures, fill_holes
from mestereo.fusion.masks import all_finite, any_over, finite
from mestereo.fusion.measures import _check_kernel, contrast_weight, well_exposedness
from mestereo.fusion.parameters import PositiveScalar, check_real
from mestereo.fusion.pyramid import pyramid_blend
from mestereo.fusion.weights import combine_weights, weighted_median


def _check_inputs(
    disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None,
    needs_right: bool = False,
) -> None:
    """The fusions' inputs; ``needs_right``: the fusion weights by left-right consistency."""
    if disparities_right is not None:
        check_tensor(disparities_right, "disparities_right")
        if disparities_right.shape != getattr(disparities, "shape", None):
            raise ValueError(
                f"disparities_right {tuple(disparities_right.shape)} must have the shape of disparities "
                f"{tuple(getattr(disparities, 'shape', ()))}"
            )
    check_tensor(disparities, "disparities")
    check_tensor(images, "images")
    check_shape(disparities, "disparities", "B,N,1,H,W")
    check_shape(images, "images", "B,N,3,H,W")
    check_float(disparities, "disparities")
    check_float(images, "images")
    check_same_sizes(disparities, "disparities", images, "images", dims=(0, 1, 3, 4))
    check_range(images, "images")
    if needs_right and disparities_right is None:
        raise ValueError("disparities_right is needed: this fusion weights by left-right consistency")


class DisparityFusion(nn.Module):
    """Fuse N disparity maps with contrast and well-exposedness weights and a Laplacian-pyramid blend.

    ``forward(disparities (B, N, 1, H, W), images (B, N, 3, H, W)) -> (B, 1, H, W)``: contrast is
    ``|Laplacian|`` of each disparity map followed by a median blur, well-exposedness
    ``exp(-(g - 0.5)^2 / 2 sigma^2)`` of each grey (left) image; ``W_k = C_k^w_C E_k^w_E``,
    normalised over the exposures, blends the maps level by level (equation 4).

    NaN marks an invalid disparity: it gets weight 0 and is filled (from the exposures valid at
    that pixel, else from its surroundings) before any filtering, so it never reaches a valid pixel;
    the output is NaN only where every exposure is invalid (unless ``fill``), and clamped at 0 where
    the pyramid blend overshoots. Disparities are >= 0: negative inputs fuse to 0 with either
    ``method`` (the same clamp). N = 1 returns its map unchanged.

    Beyond the paper, three confidence measures (off by default, see :mod:`mestereo.fusion.confidence`)
    join the product with their own exponents: left–right ``consistency`` (needs the right-view
    disparities: ``forward(disparities, images, disparities_right)``), the ``snr`` of the image
    texture against the expected sensor noise, and the matcher ``confidence`` (the share of valid
    matches around each pixel, for backends such as SGBM that leave doubtful matches as holes).

    Args:
        contrast: exponent ``w_C`` (0 switches contrast off exactly).
        exposure: exponent ``w_E`` (0 switches well-exposedness off exactly).
        consistency, snr, confidence: exponents of the confidence measures (0 = off).
        sigma: well-exposedness width (0.2 in the paper).
        levels: pyramid levels, default all (``floor(log2(min(H, W))) + 1``); 1 = weighted average.
        median_kernel: odd median window applied to the contrast (1 = none).
        learnable: make the exponents, sigma and tau ``nn.Parameter`` s, kept positive by ``exp``.
        tau: tolerance (px) of the left–right check.
        window: box size of the SNR statistics and of the matcher confidence.
        response: camera response assumed by the SNR noise model (``"srgb"`` or ``"gamma"``).
        fill: fill the pixels no exposure has instead of NaN: edge-aware from the left images
            (:func:`~mestereo.fusion.holes.fill_holes`, guided by their mean grey level) when the blend knows
            them (``images=`` to :meth:`blend`, or the images of the :meth:`weights` call that made the very
            weights it blends, as in :class:`~mestereo.StereoFusionPipeline`), else a plain push–pull.
        fill_sigma: colour tolerance (grey levels in [0, 1]) of the edge-aware fill.
        method: ``"pyramid"``, the paper's Laplacian-pyramid blend (equation 4), or ``"median"``, the
            per-pixel weighted median of the exposures (:func:`~mestereo.fusion.weights.weighted_median`:
            it picks one exposure's value where they disagree instead of averaging them; ``levels``
            does not apply, and the weights get no gradient through it).

    Example:
        >>> fusion = DisparityFusion()
        >>> d = 10 + torch.rand(1, 3, 1, 32, 48)
        >>> fusion(d, torch.rand(1, 3, 3, 32, 48)).shape
        torch.Size([1, 1, 32, 48])
    """

    def __init__(
        self,
        contrast: float = 1.0,
        exposure: float = 1.0,
        sigma: float = 0.2,
        levels: int | None = None,
        median_kernel: int = 3,
        learnable: bool = False,
        consistency: float = 0.0,
        snr: float = 0.0,
        confidence: float = 0.0,
        tau: float = 1.0,
        window: int = 7,
        response: str = "srgb",
        fill: bool = False,
        method: str = "pyramid",
        fill_sigma: float = 0.1,
    ) -> None:
        super().__init__()
        if not check_real(fill_sigma, "fill_sigma") > 0:
            raise ValueError(f"fill_sigma must be positive, got {fill_sigma!r}")
        check_response(response)
        if method not in ("pyramid", "median"):
            raise ValueError(f"method must be 'pyramid' or 'median', got {method!r}")
        if not check_real(tau, "tau") > 0:
            raise ValueError(f"tau must be positive, got {tau!r}")
        if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
            raise ValueError(f"window must be a positive odd integer, got {window!r}")
        _check_kernel(median_kernel)
        if not check_real(sigma, "sigma") > 0:
            raise ValueError(f"sigma must be positive, got {sigma!r}")
        if levels is not None and (isinstance(levels, bool) or not isinstance(levels, int) or levels < 1):
            raise ValueError(f"levels must be a positive integer or None, got {levels!r}")
        self.contrast = PositiveScalar(contrast, learnable, "contrast")
        self.exposure = PositiveScalar(exposure, learnable, "exposure")
        # a width is learnable only while its measure is on: an unused parameter would get no gradient
        self.sigma = PositiveScalar(sigma, learnable and exposure != 0, "sigma")
        self.consistency = PositiveScalar(consistency, learnable, "consistency")
        self.snr = PositiveScalar(snr, learnable, "snr")
        self.confidence = PositiveScalar(confidence, learnable, "confidence")
        self.tau = PositiveScalar(tau, learnable and consistency != 0, "tau")
        self.levels = levels
        self.median_kernel = median_kernel
        self.window = window
        self.response = response
        self.fill = fill
        self.fill_sigma = float(fill_sigma)
        self.method = method
        self._guide = FillGuide()

    @property
    def needs_right(self) -> bool:
        """Whether :meth:`weights` needs the right-view disparities (left–right consistency is on)."""
        return not self.consistency.is_off

    def weights(
        self, disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Normalised fusion weights ``(B, N, 1, H, W)``; 0 on invalid pixels, sum 1 over N."""
        _check_inputs(disparities, images, disparities_right, self.needs_right)
        complete = all_finite(disparities)
        valid = None if complete else finite(disparities)
        dt = disparities.dtype
        measures, exponents = [], []
        if not self.contrast.is_off:
            filled = disparities
            if not complete:
                filled = fill_across_exposures(disparities, valid)
            measures.append(contrast_weight(filled, self.median_kernel))
            exponents.append(self.contrast.exponent(dt))
        if not self.exposure.is_off:
            e = well_exposedness(images.to(dt), self.sigma().to(dt), mode="grey")
            measures.append(e)
            exponents.append(self.exposure.exponent(dt))
        if not self.consistency.is_off:
            measures.append(lr_consistency(disparities, disparities_right, self.tau().to(dt)))
            exponents.append(self.consistency.exponent(dt))
        if not self.snr.is_off:
            measures.append(signal_to_noise(images.to(dt), self.window, response=self.response))
            exponents.append(self.snr.exponent(dt))
        if not self.confidence.is_off:
            measures.append(valid_density(disparities, self.window))
            exponents.append(self.confidence.exponent(dt))
        if not measures:
            weights = combine_weights([], [], valid=finite(disparities))
        else:
            weights = combine_weights(measures, exponents, valid=valid)
        if self.fill:
            self._guide.remember(weights, images)
        return weights

    def _fill(self, fused: torch.Tensor, known: torch.Tensor, weights: torch.Tensor | None,
              images: torch.Tensor | None) -> torch.Tensor:
        return fill_holes(fused, known, self._guide.images_for(weights, images), self.fill_sigma)

    def _single(self, disparities: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        # one exposure: nothing to weigh, its map is the result
        out = disparities[:, 0]
        return self._fill(out, finite(out), None, images) if self.fill else out

    def blend(
        self, disparities: torch.Tensor, weights: torch.Tensor, images: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Pyramid blend of ``disparities (B, N, 1, H, W)`` with ``weights`` from :meth:`weights`.

        ``images`` (the left images ``(B, N, 3, H, W)``) guide the edge-aware ``fill``; see ``fill``."""
        if disparities.shape[1] == 1:
            return self._single(disparities, images)
        if self.method == "median":
            # as the pyramid blend: disparities are >= 0, a negative input fuses to 0
            fused = weighted_median(disparities, weights).clamp_min(0)
            return self._fill(fused, finite(fused), weights, images) if self.fill else fused
        # the Laplacian blend can overshoot below 0 next to strong edges: disparities stay >= 0
        if all_finite(disparities):
            return pyramid_blend(disparities, weights, self.levels).clamp_min(0)
        valid = finite(disparities)
        fused = pyramid_blend(fill_across_exposures(disparities, valid, weights), weights, self.levels).clamp_min(0)
        any_valid = any_over(valid, 1)
        if self.fill:
            return self._fill(fused, any_valid, weights, images)
        return torch.where(any_valid, fused, torch.full_like(fused, float("nan")))

    def forward(
        self, disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None
    ) -> torch.Tensor:
        if disparities.shape[1:2] == (1,) and disparities.ndim == 5:
            _check_inputs(disparities, images, disparities_right)
            return self._single(disparities, images)
        return self.blend(disparities, self.weights(disparities, images, disparities_right), images)
