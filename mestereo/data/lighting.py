"""Named illumination fields: a scene lit unevenly, so that it spans more stops than one exposure holds.

A field is a gain in linear light, ``(B, 1, H, W)``, that multiplies the radiance before exposure
(:func:`mestereo.data.simulate_exposures`). Each preset is a log2 gain that spans (up to) ``stops``
stops from the darkest part of the scene to the brightest, shifted so that its mean over the image
is 0: EV 0 stays the metered exposure, as a camera's auto-exposure would set it, and a bracket of
EVs around 0 is centred on the scene.

- ``"uniform"``: gain 1 everywhere (the scene as it is);
- ``"ramp"``: a horizontal log-linear ramp, dark on the left, bright on the right;
- ``"diagonal"``: the same ramp from the top-left corner to the bottom-right one;
- ``"spot"``: a bright spotlight (a Gaussian in log gain) on a dim scene;
- ``"two_spots"``: two spotlights of different sizes;
- ``"vignette"``: bright centre, dark corners (log gain falls with the squared radius);
- ``"window"``: a soft-edged bright rectangle, like sunlight through a window, on a dim room.

The field belongs to the scene, not to the camera: a scene point must get the same gain in both
views. :func:`stereo_illumination` therefore evaluates the preset for the right view at the left
image position of the scene point that each right pixel sees, ``x_left = x_right + d``. The
right-view disparity ``d`` is not known, so it is found by a fixed-point iteration
``x <- x_right + D(x)`` on the left disparity ``D`` (three steps, linear interpolation along the
row); unknown (NaN) left disparities are first filled with a smooth, normalised-convolution average
of the known ones. Where the left disparity is right the two views agree exactly; at occlusion
boundaries, and in regions seen by the right camera only, the right field is a smooth guess.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import kornia
import torch
import torch.nn.functional as F

from mestereo._checks import check_float, check_tensor

LogGain = Callable[[torch.Tensor, torch.Tensor, int, int, float], torch.Tensor]


def _uniform(x, y, height, width, stops):
    return torch.zeros_like(x + y)


def _ramp(x, y, height, width, stops):
    return stops * ((x + 0.5) / width - 0.5)


def _diagonal(x, y, height, width, stops):
    return stops * (((x + 0.5) / width + (y + 0.5) / height) / 2 - 0.5)


def _gaussian(x, y, height, width, cx, cy, sigma):
    """A Gaussian bump at (cx, cy) (fractions of width/height), ``sigma`` a fraction of the long side."""
    side = max(height, width)
    r2 = ((x + 0.5 - cx * width) ** 2 + (y + 0.5 - cy * height) ** 2) / side**2
    return torch.exp(-r2 / (2 * sigma**2))


def _spot(x, y, height, width, stops):
    return stops * (_gaussian(x, y, height, width, 0.6, 0.4, 0.18) - 0.5)


def _two_spots(x, y, height, width, stops):
    big = _gaussian(x, y, height, width, 0.3, 0.45, 0.15)
    small = _gaussian(x, y, height, width, 0.75, 0.6, 0.08)
    return stops * (torch.maximum(big, small) - 0.5)


def _vignette(x, y, height, width, stops):
    r2 = ((x + 0.5) / width - 0.5) ** 2 + ((y + 0.5) / height - 0.5) ** 2
    return stops * (0.5 - r2 / 0.5)


def _window(x, y, height, width, stops):
    edge = 0.04 * max(height, width)
    inside_x = torch.sigmoid((x - 0.15 * width) / edge) * torch.sigmoid((0.55 * width - x) / edge)
    inside_y = torch.sigmoid((y - 0.1 * height) / edge) * torch.sigmoid((0.7 * height - y) / edge)
    return stops * (inside_x * inside_y - 0.5)


LIGHTINGS: dict[str, LogGain] = {
    "uniform": _uniform,
    "ramp": _ramp,
    "diagonal": _diagonal,
    "spot": _spot,
    "two_spots": _two_spots,
    "vignette": _vignette,
    "window": _window,
}
"""Preset name -> log2 gain as a function of pixel coordinates ``(x, y, height, width, stops)``."""


def _preset(name: str) -> LogGain:
    if name not in LIGHTINGS:
        raise ValueError(f"lighting must be one of {sorted(LIGHTINGS)}, got {name!r}")
    return LIGHTINGS[name]


def _check_stops(stops: float) -> float:
    stops = float(stops)
    if not (math.isfinite(stops) and stops >= 0):
        raise ValueError(f"stops must be a finite number >= 0, got {stops}")
    return stops


def illumination(
    name: str,
    height: int,
    width: int,
    *,
    stops: float = 6.0,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """The gain field of a preset for one view: ``(1, 1, H, W)`` in linear light.

    Example:
        >>> field = illumination("ramp", 4, 8, stops=6.0)
        >>> field.shape, round(torch.log2(field.max() / field.min()).item(), 2)
        (torch.Size([1, 1, 4, 8]), 5.25)
    """
    preset = _preset(name)
    stops = _check_stops(stops)
    y, x = torch.meshgrid(
        torch.arange(height, device=device, dtype=dtype), torch.arange(width, device=device, dtype=dtype),
        indexing="ij",
    )
    log_gain = preset(x, y, height, width, stops)
    return torch.exp2(log_gain - log_gain.mean())[None, None]


def fill_disparity(disparity: torch.Tensor) -> torch.Tensor:
    """Replace NaN disparities by a smooth average of the known ones: ``(B, 1, H, W)`` -> same.

    A normalised convolution (known values and their mask averaged over blocks of about 1/32 of the
    short side, blurred, divided, and upsampled bilinearly); a map with no known value becomes 0.

    Example:
        >>> d = torch.full((1, 1, 8, 8), 5.0); d[..., 2:4, 2:4] = float("nan")
        >>> fill_disparity(d).isnan().any().item(), round(fill_disparity(d)[0, 0, 3, 3].item(), 4)
        (False, 5.0)
    """
    valid = torch.isfinite(disparity)
    if valid.all():
        return disparity
    height, width = disparity.shape[-2:]
    block = max(1, min(height, width) // 32)
    values = torch.where(valid, disparity, torch.zeros_like(disparity))
    num = F.avg_pool2d(values, block, ceil_mode=True)
    den = F.avg_pool2d(valid.to(disparity.dtype), block, ceil_mode=True)
    sigma = 2.0
    num = kornia.filters.gaussian_blur2d(num, (9, 9), (sigma, sigma), border_type="replicate")
    den = kornia.filters.gaussian_blur2d(den, (9, 9), (sigma, sigma), border_type="replicate")
    # blocks far from any known value: fall back to the mean of the known values of that map
    count = valid.flatten(1).sum(1).clamp_min(1).to(disparity.dtype)
    mean = values.flatten(1).sum(1) / count
    smooth = torch.where(den > 1e-3, num / den.clamp_min(1e-3), mean.view(-1, 1, 1, 1))
    smooth = F.interpolate(smooth, size=(height, width), mode="bilinear", align_corners=False)
    return torch.where(valid, disparity, smooth)


def _sample_rows(values: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``values`` (B, 1, H, W) at fractional column ``x`` of the same row, clamped to the image."""
    width = values.shape[-1]
    x = x.clamp(0, width - 1)
    left = x.floor().long().clamp(max=width - 2) if width > 1 else x.floor().long()
    right = (left + 1).clamp(max=width - 1)
    t = x - left.to(x.dtype)
    return torch.gather(values, -1, left) * (1 - t) + torch.gather(values, -1, right) * t


def right_view_positions(disparity: torch.Tensor, iterations: int = 3) -> torch.Tensor:
    """For each right-view pixel, the left-view column of the scene point it sees: ``(B, 1, H, W)``.

    Solves ``x_left = x_right + D(x_left)`` by fixed-point iteration on the left disparity ``D``
    (NaN filled by :func:`fill_disparity`).

    Example:
        >>> right_view_positions(torch.full((1, 1, 2, 6), 2.0))[0, 0, 0]
        tensor([2., 3., 4., 5., 6., 7.])
    """
    filled = fill_disparity(disparity)
    width = disparity.shape[-1]
    x_right = torch.arange(width, device=disparity.device, dtype=disparity.dtype).expand_as(filled)
    x_left = x_right + filled
    for _ in range(iterations):
        x_left = x_right + _sample_rows(filled, x_left)
    return x_left


def stereo_illumination(name: str, disparity: torch.Tensor, *, stops: float = 6.0) -> torch.Tensor:
    """Gain fields of a preset for both views of a scene: ``(B, 1, H, W)`` disparity -> ``(B, 2, 1, H, W)``.

    View 0 is the preset on the left image; view 1 is the same field carried to the right image
    through the disparity (see the module notes). ``disparity`` is the left-view ground truth, NaN
    where unknown; a ``(1, H, W)`` map gives ``(1, 2, 1, H, W)``.

    Example:
        >>> fields = stereo_illumination("ramp", torch.full((1, 1, 4, 16), 3.0), stops=4.0)
        >>> fields.shape, torch.allclose(fields[0, 1, 0, :, 0], fields[0, 0, 0, :, 3])
        (torch.Size([1, 2, 1, 4, 16]), True)
    """
    check_tensor(disparity, "disparity")
    check_float(disparity, "disparity")
    if disparity.ndim == 3:
        disparity = disparity[None]
    if disparity.ndim != 4 or disparity.shape[1] != 1:
        raise ValueError(f"disparity must have shape (B, 1, H, W) or (1, H, W), got {tuple(disparity.shape)}")
    preset = _preset(name)
    stops = _check_stops(stops)
    batch, _, height, width = disparity.shape
    y, x = torch.meshgrid(
        torch.arange(height, device=disparity.device, dtype=disparity.dtype),
        torch.arange(width, device=disparity.device, dtype=disparity.dtype),
        indexing="ij",
    )
    left = preset(x, y, height, width, stops)
    metered = left.mean()
    right = preset(right_view_positions(disparity), y, height, width, stops)
    return torch.exp2(torch.stack([left.expand(batch, 1, height, width), right], dim=1) - metered)
