"""Confidence measures that say where each exposure's disparity is reliable, beyond the paper's two.

- :func:`lr_consistency`: agreement of the left-view disparity with the right-view one,
  ``|d_L(x) - d_R(x - d_L(x))|``, turned into ``exp(-err^2 / 2 tau^2)``;
- :func:`signal_to_noise`: how much of the local texture of the grey image is signal rather than
  the sensor noise expected at that grey level (the camera model of :mod:`mestereo.sensor`, which
  :func:`mestereo.data.simulate_exposures` draws from), ``max(var - noise^2, 0) / var``;
- :func:`valid_density`: the share of matched pixels around each pixel, a matcher confidence for
  backends (such as SGBM) that mark doubtful matches as holes.

Each takes and returns stacks ``(B, N, 1, H, W)`` (or ``(B, 1, H, W)``) and gives values in [0, 1].
"""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_tensor
from mestereo.fusion.boxfilter import box_mean
from mestereo.fusion.masks import all_finite, finite
from mestereo.fusion.measures import grey
from mestereo.fusion.parameters import PositiveScalar, check_real
from mestereo.numerics import exp_floored

# the simulation's sensor (mestereo.sensor), under the names this module has always given it
from mestereo.sensor import DEFAULT_FULL_WELL as FULL_WELL
from mestereo.sensor import DEFAULT_READ_NOISE as READ_NOISE
from mestereo.sensor import QUANTISATION_STD as QUANTISATION_STD
from mestereo.sensor import check_invertible_response as check_response
from mestereo.sensor import recorded_noise_std as expected_noise_std


def _as_maps(x: torch.Tensor, name: str) -> tuple[torch.Tensor, tuple[int, ...]]:
    check_tensor(x, name)
    check_float(x, name)
    if x.ndim not in (4, 5) or x.shape[-3] != 1:
        raise ValueError(f"{name} must have shape (B, 1, H, W) or (B, N, 1, H, W), got {tuple(x.shape)}")
    return x.reshape(-1, 1, *x.shape[-2:]), tuple(x.shape)


def _row_taps(x: torch.Tensor, width: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Linear-interpolation taps at fractional columns ``x``: left and right column, weight, whether inside."""
    inside = (x >= 0) & (x <= width - 1)
    xc = x.clamp(0, width - 1)
    left = xc.detach().floor().long().clamp(max=max(width - 2, 0))
    right = (left + 1).clamp(max=width - 1)
    return left, right, xc - left.to(x.dtype), inside


def _lerp_rows(values: torch.Tensor, left: torch.Tensor, right: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    return torch.gather(values, -1, left) * (1 - t) + torch.gather(values, -1, right) * t


def lr_consistency(
    disparity: torch.Tensor, disparity_right: torch.Tensor, tau: float | torch.Tensor = 1.0
) -> torch.Tensor:
    """Left–right consistency confidence ``exp(-|d_L(x) - d_R(x - d_L(x))|^2 / (2 tau^2))``.

    ``d_R`` is sampled with linear interpolation along the row. A pixel whose match falls outside
    the right view, or where either map is NaN, gets 0.

    Args:
        disparity: left-view disparities ``(B, [N,] 1, H, W)``, NaN where invalid.
        disparity_right: right-view disparities of the same shape.
        tau: tolerance in pixels.

    Example:
        >>> dl = torch.full((1, 1, 1, 6), 2.0); dr = torch.full((1, 1, 1, 6), 2.0)
        >>> lr_consistency(dl, dr)[0, 0, 0, 2:].tolist()
        [1.0, 1.0, 1.0, 1.0]
    """
    left, shape = _as_maps(disparity, "disparity")
    right, shape_r = _as_maps(disparity_right, "disparity_right")
    if shape != shape_r:
        raise ValueError(f"disparity {shape} and disparity_right {shape_r} must have the same shape")
    # maps without holes skip the masks (the same result: a mask of ones interpolates to ~1)
    complete_l, complete_r = all_finite(left), all_finite(right)
    valid_l = None if complete_l else finite(left)
    left0 = left if complete_l else torch.where(valid_l, left, torch.zeros_like(left))
    valid_r = None if complete_r else finite(right)
    right0 = right if complete_r else torch.where(valid_r, right, torch.zeros_like(right))
    columns = torch.arange(left.shape[-1], device=left.device, dtype=left.dtype)
    taps = _row_taps(columns - left0, left.shape[-1])
    sampled = _lerp_rows(right0, *taps[:3])
    ok = taps[3]
    if valid_l is not None:
        ok = ok & valid_l
    if valid_r is not None:
        ok = ok & (_lerp_rows(valid_r.to(left.dtype), *taps[:3]) > 0.999)
    err2 = (left0 - sampled) ** 2
    conf = exp_floored(-err2 / (2 * tau * tau))  # errors of tens of px: see mestereo.numerics
    return torch.where(ok, conf, torch.zeros_like(conf)).reshape(shape)


def signal_to_noise(
    images: torch.Tensor,
    window: int = 7,
    *,
    full_well: float = FULL_WELL,
    read_noise: float = READ_NOISE,
    response: str = "srgb",
    gamma: float = 2.2,
) -> torch.Tensor:
    """Texture reliability ``max(var - noise^2, 0) / (var + eps)`` of the grey image, in [0, 1].

    ``var`` is the local variance of the grey level over a ``window`` box; ``noise`` is
    :func:`expected_noise_std` at the local mean. Equals ``snr^2 / (1 + snr^2)`` for
    ``snr = signal texture / noise``: 0 on flat, clipped or noise-dominated regions, near 1 on
    well-lit texture.

    Args:
        images: ``(B, [N,] 3, H, W)`` in [0, 1].
        window: odd box size of the local statistics.

    Example:
        >>> signal_to_noise(torch.full((1, 3, 9, 9), 0.5)).max().item()
        0.0
    """
    check_tensor(images, "images")
    check_float(images, "images")
    if images.ndim not in (4, 5) or images.shape[-3] != 3:
        raise ValueError(f"images must have shape (B, 3, H, W) or (B, N, 3, H, W), got {tuple(images.shape)}")
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd integer, got {window!r}")
    lead = images.shape[:-3]
    g = grey(images).reshape(-1, 1, *images.shape[-2:])
    # the two box means (of g and of g^2) in one pass of separable running sums
    moments = box_mean(torch.cat([g, g * g], dim=1), window, "reflect")
    mean, mean_sq = moments[:, :1], moments[:, 1:]
    var = (mean_sq - mean * mean).clamp_min(0)
    noise2 = _per_pixel_noise_std(mean, full_well=full_well, read_noise=read_noise, response=response, gamma=gamma) ** 2
    conf = (var - noise2).clamp_min(0) / (var + 1e-12)
    return conf.reshape(*lead, 1, *images.shape[-2:])


def _per_pixel_noise_std(mean: torch.Tensor, **model) -> torch.Tensor:
    """:func:`expected_noise_std` of one-channel maps, evaluated on a three-channel view of their values.

    The model is per pixel, but Kornia's sRGB transfers take three channels, so a one-channel input
    would be expanded to three copies; laying the values out as three channels instead computes each
    value once. Every step is elementwise, so the result is the same up to the last bit of ``pow``
    (its vectorised and scalar loops round differently, and the layout moves values between them).
    """
    flat = mean.reshape(-1)
    extra = (-flat.numel()) % 3
    if extra:
        flat = torch.cat([flat, flat[:1].expand(extra)])
    noise = expected_noise_std(flat.view(3, -1, 1), **model)
    return noise.reshape(-1)[: mean.numel()].view(mean.shape)


def valid_density(disparity: torch.Tensor, window: int = 7) -> torch.Tensor:
    """Share of valid (finite) disparities in a ``window`` box around each pixel; 0 on a hole.

    Example:
        >>> d = torch.ones(1, 1, 1, 5); d[..., 0] = float("nan")
        >>> [round(v, 4) for v in valid_density(d, 3)[0, 0, 0].tolist()]
        [0.0, 0.6667, 1.0, 1.0, 1.0]
    """
    flat, shape = _as_maps(disparity, "disparity")
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd integer, got {window!r}")
    valid = finite(flat)
    density = box_mean(valid.to(flat.dtype), window, "replicate")
    return torch.where(valid, density, torch.zeros_like(density)).reshape(shape)


class LeftRightConsistency(nn.Module):
    """Module form of :func:`lr_consistency`; ``tau`` fixed or learnable (kept positive).

    Example:
        >>> LeftRightConsistency()(torch.ones(1, 2, 1, 4, 6), torch.ones(1, 2, 1, 4, 6)).shape
        torch.Size([1, 2, 1, 4, 6])
    """

    def __init__(self, tau: float = 1.0, learnable: bool = False) -> None:
        super().__init__()
        if not check_real(tau, "tau") > 0:
            raise ValueError(f"tau must be positive, got {tau!r}")
        self.tau = PositiveScalar(tau, learnable, "tau")

    def forward(self, disparity: torch.Tensor, disparity_right: torch.Tensor) -> torch.Tensor:
        return lr_consistency(disparity, disparity_right, self.tau().to(disparity.dtype))


class SignalToNoise(nn.Module):
    """Module form of :func:`signal_to_noise`.

    Example:
        >>> SignalToNoise(window=5)(torch.rand(1, 3, 3, 16, 16)).shape
        torch.Size([1, 3, 1, 16, 16])
    """

    def __init__(
        self, window: int = 7, full_well: float = FULL_WELL, read_noise: float = READ_NOISE, response: str = "srgb"
    ) -> None:
        super().__init__()
        check_response(response)
        self.window, self.full_well, self.read_noise, self.response = window, full_well, read_noise, response

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return signal_to_noise(
            images, self.window, full_well=self.full_well, read_noise=self.read_noise, response=self.response
        )


class ValidDensity(nn.Module):
    """Module form of :func:`valid_density`.

    Example:
        >>> ValidDensity(5)(torch.ones(1, 3, 1, 8, 8)).min().item()
        1.0
    """

    def __init__(self, window: int = 7) -> None:
        super().__init__()
        self.window = window

    def forward(self, disparity: torch.Tensor) -> torch.Tensor:
        return valid_density(disparity, self.window)
