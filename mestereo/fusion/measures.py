"""Quality measures that weight each exposure: contrast, well-exposedness and saturation (Mertens et al.).

Each takes ``(B, C, H, W)`` or a stack ``(B, N, C, H, W)`` and keeps the leading dimensions.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from kornia.filters import median_blur
from torch import nn

from mestereo._checks import check_float, check_tensor
from mestereo.fusion.parameters import PositiveScalar, check_real
from mestereo.fusion.pyramid import _pad_reflect101


def _check_maps(x: torch.Tensor, name: str, channels: int | None = None) -> None:
    check_tensor(x, name)
    check_float(x, name)
    if x.ndim not in (4, 5):
        raise ValueError(f"{name} must have shape (B, C, H, W) or (B, N, C, H, W), got {tuple(x.shape)}")
    if channels is not None and x.shape[-3] != channels:
        raise ValueError(f"{name} must have {channels} channels in dimension -3, got shape {tuple(x.shape)}")
    if 0 in x.shape:
        raise ValueError(f"{name} must not be empty, got shape {tuple(x.shape)}")


def grey(x: torch.Tensor) -> torch.Tensor:
    """Luma ``0.299 R + 0.587 G + 0.114 B`` of ``(..., 3, H, W)`` (``cv2.COLOR_RGB2GRAY``), keeping the channel.

    The terms are summed in OpenCV's order (G first, then R, then B) so that the float32 result
    matches its optimised conversion.
    """
    r, g, b = x.unbind(-3)
    return (g * 0.587 + r * 0.299 + b * 0.114).unsqueeze(-3)


def laplacian4(x: torch.Tensor) -> torch.Tensor:
    """4-neighbour Laplacian ``[0 1 0; 1 -4 1; 0 1 0]`` with reflect-101 borders (``cv2.Laplacian``, ksize=1).

    Written as shifted slices of one padded tensor; equal to ``kornia.filters.filter2d`` with that
    kernel and ``border_type="reflect"``.
    """
    lead = x.shape[:-2]
    flat = x.reshape(-1, 1, *x.shape[-2:])
    p = _pad_reflect101(flat, 1)
    centre = p[..., 1:-1, 1:-1]
    out = (p[..., :-2, 1:-1] + p[..., 2:, 1:-1]) + (p[..., 1:-1, :-2] + p[..., 1:-1, 2:]) - centre * 4
    return out.reshape(*lead, *x.shape[-2:])


def _median3(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    return torch.maximum(torch.minimum(a, b), torch.minimum(torch.maximum(a, b), c))


def median3x3(x: torch.Tensor) -> torch.Tensor:
    """Exact 3x3 median of ``(B, C, H, W)`` with replicated borders, as a comparison network.

    Each column triple is sorted once (shared by the three windows that contain it); the window's
    median is then the median of the largest minimum, the median of medians and the smallest
    maximum. Equal to ``kornia.filters.median_blur(x, 3, border_type="replicate")`` and to
    ``cv2.medianBlur(x, 3)``, several times faster on a CPU.
    """
    p = F.pad(x, (1, 1, 1, 1), mode="replicate")
    top, mid, bot = p[..., :-2, :], p[..., 1:-1, :], p[..., 2:, :]
    lo, hi = torch.minimum(top, mid), torch.maximum(top, mid)
    lo, med, hi = torch.minimum(lo, bot), torch.maximum(lo, torch.minimum(hi, bot)), torch.maximum(hi, bot)
    max_lo = torch.maximum(torch.maximum(lo[..., :-2], lo[..., 1:-1]), lo[..., 2:])
    min_hi = torch.minimum(torch.minimum(hi[..., :-2], hi[..., 1:-1]), hi[..., 2:])
    med_med = _median3(med[..., :-2], med[..., 1:-1], med[..., 2:])
    return _median3(max_lo, med_med, min_hi)


def median_filter(x: torch.Tensor, kernel_size: int) -> torch.Tensor:
    """Median over a ``kernel_size`` square window with replicated borders (as ``cv2.medianBlur``).

    Accepts ``(..., H, W)``; 3x3 uses :func:`median3x3`, larger windows Kornia's ``median_blur``.
    """
    if kernel_size <= 1:
        return x
    lead = x.shape[:-2]
    flat = x.reshape(-1, 1, *x.shape[-2:])
    if kernel_size == 3:
        out = median3x3(flat)
    else:
        out = median_blur(flat, kernel_size, border_type="replicate")
    return out.reshape(*lead, *x.shape[-2:])


def _check_kernel(kernel_size: int) -> None:
    if isinstance(kernel_size, bool) or not isinstance(kernel_size, int) or kernel_size < 1 or kernel_size % 2 == 0:
        raise ValueError(f"median_kernel must be a positive odd integer (1 = no median), got {kernel_size!r}")


def contrast_weight(x: torch.Tensor, median_kernel: int = 3) -> torch.Tensor:
    """Contrast measure: ``|Laplacian(x)|`` per channel, then a median blur (section III-B of the paper).

    Args:
        x: maps ``(B, C, H, W)`` or ``(B, N, C, H, W)`` (disparities, or grey images); no NaN.
        median_kernel: odd window of the median blur; 1 switches it off (Mertens' image contrast).

    Returns:
        a tensor of the input's shape, ``>= 0``.

    Example:
        >>> d = torch.zeros(1, 1, 5, 5); d[..., 2, 2] = 1.0
        >>> contrast_weight(d, median_kernel=1)[0, 0, 2, 1:4]
        tensor([1., 4., 1.])
    """
    _check_maps(x, "x")
    _check_kernel(median_kernel)
    return median_filter(laplacian4(x).abs(), median_kernel)


def well_exposedness(x: torch.Tensor, sigma: float | torch.Tensor = 0.2, mode: str = "grey") -> torch.Tensor:
    """Well-exposedness ``exp(-(g - 0.5)^2 / (2 sigma^2))``.

    Args:
        x: images ``(B, 3, H, W)`` / ``(B, N, 3, H, W)`` in [0, 1] (or one channel for ``mode="grey"``).
        sigma: width of the Gaussian (0.2 in the paper and in Mertens' fusion).
        mode: ``"grey"`` on the luma (the paper's disparity fusion) or ``"channels"`` for the product
            over R, G, B (Mertens' image fusion, as OpenCV).

    Returns:
        ``(..., 1, H, W)`` in (0, 1].

    Example:
        >>> well_exposedness(torch.full((1, 3, 2, 2), 0.5))[0, 0, 0, 0]
        tensor(1.)
    """
    _check_maps(x, "images")
    if mode not in ("grey", "channels"):
        raise ValueError(f"mode must be 'grey' or 'channels', got {mode!r}")
    if not isinstance(sigma, torch.Tensor) and not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma!r}")
    inv = 1.0 / (2.0 * sigma * sigma)
    if mode == "grey":
        g = grey(x) if x.shape[-3] == 3 else x
        if g.shape[-3] != 1:
            raise ValueError(f"images must have 1 or 3 channels for mode='grey', got shape {tuple(x.shape)}")
        return torch.exp(-((g - 0.5) ** 2) * inv)
    return torch.exp(-((x - 0.5) ** 2).sum(-3, keepdim=True) * inv)


def _safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    # sqrt has an infinite derivative at 0 (a grey pixel): give it a zero gradient there instead
    if not (torch.is_grad_enabled() and x.requires_grad):
        return x.sqrt()
    positive = x > 0
    return torch.where(positive, torch.where(positive, x, torch.ones_like(x)).sqrt(), torch.zeros_like(x))


_ONE_THIRD = float(torch.tensor(1.0 / 3.0, dtype=torch.float32))


def saturation(x: torch.Tensor) -> torch.Tensor:
    """Saturation: ``sqrt(sum_c (x_c - mean)^2)`` over R, G, B (OpenCV's Mertens, not divided by 3).

    The square root has a zero gradient on grey pixels, where it is not differentiable.

    Example:
        >>> abs(saturation(torch.tensor([1.0, 0.0, 0.0]).view(1, 3, 1, 1)).item() - (2 / 3) ** 0.5) < 1e-6
        True
    """
    _check_maps(x, "images", channels=3)
    r, g, b = x.unbind(-3)
    # OpenCV's float order: ((r + g) + b) times the rounded 1/3, then the squares summed in turn.
    # Grey pixels make every measure ~0, where normalisation magnifies the last bit.
    mean = (r + g + b) * _ONE_THIRD
    return _safe_sqrt((r - mean) ** 2 + (g - mean) ** 2 + (b - mean) ** 2).unsqueeze(-3)


class ContrastWeight(nn.Module):
    """Module form of :func:`contrast_weight`.

    Example:
        >>> ContrastWeight(median_kernel=3)(torch.rand(2, 3, 1, 8, 8)).shape
        torch.Size([2, 3, 1, 8, 8])
    """

    def __init__(self, median_kernel: int = 3) -> None:
        super().__init__()
        _check_kernel(median_kernel)
        self.median_kernel = median_kernel

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return contrast_weight(x, self.median_kernel)


class WellExposedness(nn.Module):
    """Module form of :func:`well_exposedness`; ``sigma`` fixed (buffer) or learnable (kept positive).

    Example:
        >>> WellExposedness(sigma=0.2)(torch.rand(1, 3, 3, 8, 8)).shape
        torch.Size([1, 3, 1, 8, 8])
    """

    def __init__(self, sigma: float = 0.2, mode: str = "grey", learnable: bool = False) -> None:
        super().__init__()
        if mode not in ("grey", "channels"):
            raise ValueError(f"mode must be 'grey' or 'channels', got {mode!r}")
        if not check_real(sigma, "sigma") > 0:
            raise ValueError(f"sigma must be positive, got {sigma!r}")
        self.mode = mode
        self.sigma = PositiveScalar(sigma, learnable, "sigma")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return well_exposedness(x, self.sigma().to(x.dtype), self.mode)


class Saturation(nn.Module):
    """Module form of :func:`saturation`.

    Example:
        >>> Saturation()(torch.rand(1, 3, 8, 8)).shape
        torch.Size([1, 1, 8, 8])
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return saturation(x)


__all__ = [
    "ContrastWeight",
    "Saturation",
    "WellExposedness",
    "contrast_weight",
    "grey",
    "laplacian4",
    "median3x3",
    "median_filter",
    "saturation",
    "well_exposedness",
]
