"""The camera model: sensor noise, camera responses and 8-bit rounding.

One model serves both sides: :mod:`mestereo.data.exposure` draws exposures with it, and the
signal-to-noise confidence of :mod:`mestereo.fusion.confidence` asks it how much noise a recorded
grey level carries. Values are linear exposure in [0, 1] (1.0 = the full well) before the response,
recorded values in [0, 1] after it.

- noise, Poisson–Gaussian: shot noise of variance ``signal / full_well`` plus read noise
  ``read_noise / full_well`` (both in electrons at base gain), :func:`noise_std`;
- a camera response, :func:`camera_response`: ``"srgb"`` (the sRGB curve), ``"gamma"``
  (``x ** (1 / gamma)``) or ``"filmic"`` (the ACES filmic fit of Narkowicz,
  ``x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)``, scaled so that 1 maps to 1, then sRGB-encoded);
  ``"srgb"`` and ``"gamma"`` can be undone, :func:`inverse_camera_response`;
- 8-bit rounding, :func:`quantize_8bit`, whose error has the standard deviation ``QUANTISATION_STD``;
- all of it at once on a recorded grey level, :func:`recorded_noise_std`.
"""

from __future__ import annotations

from collections.abc import Callable

import kornia
import torch

DEFAULT_FULL_WELL = 2000.0
"""Electrons at saturation (a phone-class sensor at a raised ISO: dark regions are visibly noisy)."""
DEFAULT_READ_NOISE = 3.0
"""Read noise in electrons rms."""
RESPONSES = ("srgb", "gamma", "filmic")
INVERTIBLE_RESPONSES = ("srgb", "gamma")
"""The responses :func:`inverse_camera_response` can undo (the noise model needs the inverse)."""
QUANTISATION_STD = 1.0 / (255.0 * 12.0**0.5)
"""An 8-bit file adds uniform rounding noise of one level: ``1 / (255 sqrt 12)``."""
GREY_NOISE_GAIN = (0.299**2 + 0.587**2 + 0.114**2) ** 0.5
"""Noise of the luma ``0.299 R + 0.587 G + 0.114 B`` relative to that of one channel (independent noise)."""

Response = str | Callable[[torch.Tensor], torch.Tensor]


def _rgb_wise(transfer: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Apply Kornia's per-pixel RGB ``transfer`` to ``(*, 3, H, W)`` or, via three copies, ``(*, 1, H, W)``."""
    if x.ndim >= 3 and x.shape[-3] == 3:
        return transfer(x)
    if x.ndim >= 3 and x.shape[-3] == 1:
        return transfer(x.expand(*x.shape[:-3], 3, *x.shape[-2:]))[..., :1, :, :]
    raise ValueError(f"values must have shape (*, 3, H, W) or (*, 1, H, W), got {tuple(x.shape)}")


def _aces(x: torch.Tensor) -> torch.Tensor:
    return x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)


def camera_response(linear: torch.Tensor, response: Response = "srgb", gamma: float = 2.2) -> torch.Tensor:
    """Map linear exposure in [0, 1] to recorded values in [0, 1].

    Args:
        linear: ``(*, 3, H, W)`` (or ``(*, 1, H, W)``) clipped linear values.
        response: ``"srgb"``, ``"gamma"``, ``"filmic"`` (see the module notes) or a callable.
        gamma: exponent of the ``"gamma"`` response.

    Example:
        >>> camera_response(torch.full((1, 3, 1, 1), 0.25), "gamma", gamma=2.0).flatten()
        tensor([0.5000, 0.5000, 0.5000])
    """
    if callable(response):
        return response(linear)
    if response == "srgb":
        return _rgb_wise(kornia.color.linear_rgb_to_rgb, linear)
    if response == "gamma":
        if not gamma > 0:
            raise ValueError(f"gamma must be positive, got {gamma}")
        tiny = torch.finfo(linear.dtype).tiny
        return torch.where(linear > 0, linear.clamp_min(tiny) ** (1.0 / gamma), torch.zeros_like(linear))
    if response == "filmic":
        one = torch.ones((), dtype=linear.dtype, device=linear.device)
        return _rgb_wise(kornia.color.linear_rgb_to_rgb, _aces(linear) / _aces(one))
    raise ValueError(f"response must be one of {RESPONSES} or a callable, got {response!r}")


def check_invertible_response(response: str) -> None:
    """Raise a ``ValueError`` unless :func:`inverse_camera_response` can undo ``response``."""
    if response not in INVERTIBLE_RESPONSES:
        raise ValueError(f"response must be one of {INVERTIBLE_RESPONSES} for the noise model, got {response!r}")


def inverse_camera_response(recorded: torch.Tensor, response: str = "srgb", gamma: float = 2.2) -> torch.Tensor:
    """Take recorded values in [0, 1] back to linear exposure: the inverse of :func:`camera_response`.

    Args:
        recorded: ``(*, 3, H, W)`` or ``(*, 1, H, W)``.
        response: ``"srgb"`` or ``"gamma"``.
        gamma: exponent of the ``"gamma"`` response.

    Example:
        >>> inverse_camera_response(torch.full((1, 1, 1, 1), 0.5), "gamma", gamma=2.0).item()
        0.25
    """
    if response == "srgb":
        return _rgb_wise(kornia.color.rgb_to_linear_rgb, recorded)
    check_invertible_response(response)
    return recorded.clamp_min(0) ** gamma


def noise_std(
    signal: torch.Tensor, *, full_well: float = DEFAULT_FULL_WELL, read_noise: float = DEFAULT_READ_NOISE
) -> torch.Tensor:
    """Standard deviation of the sensor noise at a linear exposed ``signal`` (1.0 = saturation).

    ``sqrt(signal / full_well + (read_noise / full_well) ** 2)``: shot noise (Poisson in electrons)
    plus read noise, in the same units as ``signal``. Negative signals count as 0. Reuse it for
    signal-to-noise weights: ``snr = signal / noise_std(signal)``.

    Example:
        >>> noise_std(torch.tensor([0.0, 1.0]), full_well=10000.0, read_noise=0.0)
        tensor([0.0000, 0.0100])
    """
    if not full_well > 0 or not read_noise >= 0:
        raise ValueError(f"full_well must be > 0 and read_noise >= 0, got {full_well} and {read_noise}")
    variance = signal.clamp_min(0) / full_well + (read_noise / full_well) ** 2
    tiny = torch.finfo(signal.dtype).tiny
    return torch.where(variance > 0, variance.clamp_min(tiny).sqrt(), torch.zeros_like(variance))


def quantize_8bit(values: torch.Tensor) -> torch.Tensor:
    """Round [0, 1] values to the 256 levels of an 8-bit file; the gradient passes straight through.

    Example:
        >>> quantize_8bit(torch.tensor([0.0, 0.5, 1.0])) * 255
        tensor([  0., 128., 255.])
    """
    rounded = torch.round(values * 255.0) / 255.0
    return values + (rounded - values).detach()


def recorded_noise_std(
    g: torch.Tensor,
    *,
    full_well: float = DEFAULT_FULL_WELL,
    read_noise: float = DEFAULT_READ_NOISE,
    response: str = "srgb",
    gamma: float = 2.2,
) -> torch.Tensor:
    """Standard deviation of the sensor noise on a recorded grey level ``g`` in [0, 1].

    The recorded value is taken back to linear light, the Poisson–Gaussian noise of
    :func:`noise_std` (for the luma of three channels, ``GREY_NOISE_GAIN``) is evaluated there and
    carried through the camera response by a central difference at the noise scale; the 8-bit
    rounding adds its own. Dark pixels get far more noise relative to their texture, since the
    response steepens near black.

    Args:
        g: ``(*, 1, H, W)`` recorded grey levels.
        full_well: electrons at saturation.
        read_noise: read noise in electrons rms.
        response: ``"srgb"`` or ``"gamma"``.
        gamma: exponent of the ``"gamma"`` response.

    Example:
        >>> n = recorded_noise_std(torch.tensor([0.05, 0.5]).view(1, 1, 1, 2))
        >>> bool(n[..., 0] > n[..., 1])  # the response steepens near black
        True
    """
    # in place on the fresh intermediates (the same values, fewer passes over new memory)
    s = inverse_camera_response(g, response, gamma).clamp_(0, 1)
    sigma_s = noise_std(s, full_well=full_well, read_noise=read_noise).mul_(GREY_NOISE_GAIN)
    up = camera_response(torch.add(s, sigma_s).clamp_(max=1.0), response, gamma)
    down = camera_response(torch.sub(s, sigma_s).clamp_(min=0.0), response, gamma)
    return up.sub_(down).mul_(0.5).square_().add_(QUANTISATION_STD**2).sqrt_()  # the half difference, with rounding
