"""Reinhard's global tone mapping (Reinhard et al. 2002, equations 1-4): radiance -> a displayable sRGB preview.

Per image, with the Rec. 709 luminance ``L`` of the linear radiance:

1. the log-average luminance ``L_avg = exp(mean(ln(L + delta)))``;
2. the scaled luminance ``L_s = key L / L_avg`` (``key = 0.18``: middle grey);
3. the display luminance ``L_d = L_s (1 + L_s / L_white^2) / (1 + L_s)``, ``L_white`` the smallest
   scaled luminance mapped to white (by default the image's largest, ``inf`` for ``L_s / (1 + L_s)``);
4. colours scaled by ``L_d / L``, clipped to [0, 1] and sRGB-encoded (Kornia).

Every step is differentiable. Multiplying the radiance by a constant leaves the result unchanged
(up to ``delta``), so the unknown scale of a recovered radiance map does not matter.
"""

from __future__ import annotations

import kornia
import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_shape, check_tensor

REC709 = (0.2126, 0.7152, 0.0722)


def luminance(radiance: torch.Tensor) -> torch.Tensor:
    """Rec. 709 luminance ``(B, 1, H, W)`` of linear RGB ``(B, 3, H, W)``.

    Example:
        >>> luminance(torch.ones(1, 3, 2, 2)).flatten()
        tensor([1., 1., 1., 1.])
    """
    weights = torch.tensor(REC709, dtype=radiance.dtype, device=radiance.device).reshape(1, 3, 1, 1)
    return (radiance * weights).sum(1, keepdim=True)


def _check_parameters(key: float, white: float | None, delta: float) -> None:
    if not key > 0 or not delta > 0 or (white is not None and not white > 0):
        raise ValueError(f"key, delta and white must be > 0, got key={key}, delta={delta}, white={white}")


def tonemap_reinhard(
    radiance: torch.Tensor, key: float = 0.18, white: float | None = None, delta: float = 1e-6, srgb: bool = True
) -> torch.Tensor:
    """Reinhard's global operator: ``(B, 3, H, W)`` linear radiance >= 0 -> ``(B, 3, H, W)`` in [0, 1].

    Args:
        radiance: linear RGB radiance, any scale.
        key: the scene's key (the grey the log-average luminance maps to).
        white: scaled luminance that maps to white; ``None`` = the image's largest, ``float("inf")``
            = no burn-out term.
        delta: added before the log so black pixels count.
        srgb: sRGB-encode the result (for a PNG); ``False`` leaves it linear.

    Example:
        >>> hdr = torch.rand(2, 3, 16, 16) * 1000
        >>> out = tonemap_reinhard(hdr)
        >>> out.shape, bool(out.min() >= 0), bool(out.max() <= 1)
        (torch.Size([2, 3, 16, 16]), True, True)
    """
    check_tensor(radiance, "radiance")
    check_float(radiance, "radiance")
    check_shape(radiance, "radiance", "B,3,H,W")
    check_range(radiance, "radiance", 0.0, float("inf"))
    _check_parameters(key, white, delta)
    lum = luminance(radiance)
    log_avg = torch.log(lum + delta).mean(dim=(1, 2, 3), keepdim=True).exp()
    scaled = key * lum / log_avg
    white_sq = scaled.amax(dim=(1, 2, 3), keepdim=True) ** 2 if white is None else torch.tensor(white) ** 2
    display = scaled * (1 + scaled / white_sq) / (1 + scaled)
    ratio = torch.where(lum > 0, display / lum.clamp_min(torch.finfo(lum.dtype).tiny), torch.zeros_like(lum))
    out = (radiance * ratio).clamp(0.0, 1.0)
    return kornia.color.linear_rgb_to_rgb(out) if srgb else out


class ReinhardTonemap(nn.Module):
    """Module form of :func:`tonemap_reinhard` (same arguments, checked here).

    Example:
        >>> ReinhardTonemap(key=0.25)(torch.rand(1, 3, 8, 8) * 50).shape
        torch.Size([1, 3, 8, 8])
    """

    def __init__(self, key: float = 0.18, white: float | None = None, delta: float = 1e-6, srgb: bool = True) -> None:
        super().__init__()
        _check_parameters(key, white, delta)  # a bad config value fails when it is read, not at the first image
        self.key, self.white, self.delta, self.srgb = key, white, delta, srgb

    def forward(self, radiance: torch.Tensor) -> torch.Tensor:
        return tonemap_reinhard(radiance, self.key, self.white, self.delta, self.srgb)

    def extra_repr(self) -> str:
        return f"key={self.key}, white={self.white}, delta={self.delta}, srgb={self.srgb}"
