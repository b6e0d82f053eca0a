"""Simulated exposure brackets: what a camera would record at several exposure values (EV).

The camera model, applied per pixel and channel:

1. linear radiance: the sRGB input is linearised with Kornia's sRGB transfer
   (:func:`kornia.color.rgb_to_linear_rgb`), or taken as it is with ``linear_input=True``
   (an HDR radiance map, any value >= 0);
2. exposure: multiplied by ``2 ** ev`` and by an optional illumination field (gain >= 0);
   1.0 is the saturation level (the full well);
3. sensor noise, Poisson-Gaussian: shot noise with variance ``signal / full_well`` plus read
   noise ``read_noise / full_well`` (both in electrons at base gain). The Poisson part is drawn in
   its Gaussian approximation ``signal + noise_std(signal) * n``, ``n ~ N(0, 1)``, which keeps the
   sample differentiable in the signal (a reparametrised draw) and is accurate from a few tens of
   electrons up;
4. clipping to [0, 1];
5. a camera response: ``"srgb"`` (the sRGB curve), ``"gamma"`` (``x ** (1 / gamma)``) or
   ``"filmic"`` (an S-shaped curve: the ACES filmic fit of Narkowicz,
   ``x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)``, scaled so that 1 maps to 1, then sRGB-encoded);
6. 8-bit quantisation, round to the nearest of 256 levels with a straight-through gradient.

Steps 3, 5 and 6 are the camera model of :mod:`mestereo.sensor`.

Everything but the rounding is differentiable, and the rounding passes gradients straight through;
``quantize=False`` skips it. Draws are seeded: the same seed gives the same stack.
"""

from __future__ import annotations

from collections.abc import Sequence

import kornia
import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_tensor

# The camera model lives in mestereo.sensor (the SNR confidence uses it too); re-exported here.
from mestereo.sensor import DEFAULT_FULL_WELL as DEFAULT_FULL_WELL
from mestereo.sensor import DEFAULT_READ_NOISE as DEFAULT_READ_NOISE
from mestereo.sensor import RESPONSES as RESPONSES
from mestereo.sensor import Response as Response
from mestereo.sensor import camera_response as camera_response
from mestereo.sensor import noise_std as noise_std
from mestereo.sensor import quantize_8bit as quantize_8bit


def _check_evs(evs, like: torch.Tensor) -> torch.Tensor:
    if isinstance(evs, torch.Tensor):
        evs = evs.to(device=like.device, dtype=like.dtype)
    else:
        if isinstance(evs, (int, float)) or not isinstance(evs, Sequence):
            raise TypeError(f"evs must be a sequence of exposure values, got {type(evs).__name__}")
        evs = torch.tensor([float(ev) for ev in evs], device=like.device, dtype=like.dtype)
    if evs.ndim != 1 or evs.numel() < 1:
        raise ValueError(f"evs must be a non-empty 1-D sequence, got shape {tuple(evs.shape)}")
    if not torch.isfinite(evs).all():
        raise ValueError(f"evs must be finite, got {evs.tolist()}")
    if evs.numel() > 1 and not (evs[1:] > evs[:-1]).all():
        raise ValueError(f"evs must be strictly increasing (darkest first), got {evs.tolist()}")
    return evs


def _check_image(image: torch.Tensor, name: str, linear_input: bool, min_ndim: int) -> None:
    check_tensor(image, name)
    check_float(image, name)
    if image.ndim < min_ndim or image.shape[-3] != 3 or min(image.shape[-2:]) < 1:
        layout = "*, 2, 3, H, W" if min_ndim == 4 else "*, 3, H, W"
        raise ValueError(f"{name} must have shape ({layout}), got {tuple(image.shape)}")
    if min_ndim == 4 and image.shape[-4] != 2:
        raise ValueError(f"{name} must have a view dimension of 2 at -4, got shape {tuple(image.shape)}")
    check_range(image, name, 0.0, float("inf") if linear_input else 1.0)


def _check_illumination(illumination: torch.Tensor, image: torch.Tensor, views: int | None) -> None:
    check_tensor(illumination, "illumination")
    check_float(illumination, "illumination")
    ok = illumination.ndim >= 3 and illumination.shape[-3] == 1 and illumination.shape[-2:] == image.shape[-2:]
    if views is not None:
        ok = ok and illumination.ndim >= 4 and illumination.shape[-4] in (1, views)
    if not ok:
        layout = "*, 2, 1, H, W" if views is not None else "*, 1, H, W"
        raise ValueError(
            f"illumination must have shape ({layout}) with the image's H, W = {tuple(image.shape[-2:])}, "
            f"got {tuple(illumination.shape)}"
        )
    check_range(illumination, "illumination", 0.0, float("inf"))


def _generator(seed: int, generator: torch.Generator | None, device: torch.device) -> torch.Generator:
    if generator is None:
        return torch.Generator(device=device).manual_seed(int(seed))
    if generator.device.type != device.type:
        raise ValueError(f"generator is on {generator.device}, the image on {device}")
    return generator


def _expose(
    linear: torch.Tensor,
    evs: torch.Tensor,
    axis: int,
    illumination: torch.Tensor | None,
    normal: torch.Tensor | None,
    response: Response,
    gamma: float,
    full_well: float,
    read_noise: float,
    quantize: bool,
) -> torch.Tensor:
    """The camera model on ``linear`` with a new exposure axis at ``axis`` (-4 images, -5 pairs)."""
    gains = torch.exp2(evs).reshape((-1,) + (1,) * (-axis - 1))
    signal = linear.unsqueeze(axis) * gains
    if illumination is not None:
        signal = signal * illumination.unsqueeze(axis)
    if normal is not None:
        signal = signal + noise_std(signal, full_well=full_well, read_noise=read_noise) * normal
    recorded = camera_response(signal.clamp(0.0, 1.0), response, gamma)
    return quantize_8bit(recorded) if quantize else recorded


def simulate_exposures(
    image: torch.Tensor,
    evs,
    *,
    illumination: torch.Tensor | None = None,
    linear_input: bool = False,
    response: Response = "srgb",
    gamma: float = 2.2,
    noise: bool = True,
    full_well: float = DEFAULT_FULL_WELL,
    read_noise: float = DEFAULT_READ_NOISE,
    quantize: bool = True,
    seed: int = 0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """An exposure bracket of ``image``: ``(*, 3, H, W)`` -> ``(*, N, 3, H, W)``, darkest first.

    Args:
        image: sRGB image in [0, 1], or linear radiance >= 0 with ``linear_input=True``.
        evs: N strictly increasing exposure values; EV ``e`` multiplies the linear radiance by ``2**e``.
        illumination: optional gain field ``(*, 1, H, W)`` in linear light, broadcast over channels
            and exposures (see :mod:`mestereo.data.lighting`).
        linear_input: ``image`` is already linear radiance (skip the sRGB linearisation).
        response: camera response ``"srgb"``, ``"gamma"``, ``"filmic"`` or a callable.
        gamma: exponent of the ``"gamma"`` response.
        noise: add Poisson-Gaussian sensor noise (:func:`noise_std`).
        full_well: electrons at saturation (higher = less shot noise).
        read_noise: read noise in electrons rms.
        quantize: round to 8 bits (straight-through gradient); ``False`` keeps float values.
        seed: seed of the noise draw when no ``generator`` is given (same seed, same output).
        generator: a ``torch.Generator`` on the image's device to draw the noise from instead.

    Returns:
        ``(*, N, 3, H, W)`` recorded images in [0, 1], the dtype and device of ``image``.

    Example:
        >>> image = torch.rand(2, 3, 8, 10)
        >>> simulate_exposures(image, (-2.0, 0.0, 2.0)).shape
        torch.Size([2, 3, 3, 8, 10])
    """
    _check_image(image, "image", linear_input, 3)
    ev = _check_evs(evs, image)
    if illumination is not None:
        _check_illumination(illumination, image, None)
    linear = image if linear_input else kornia.color.rgb_to_linear_rgb(image)
    normal = None
    if noise:
        shape = torch.broadcast_shapes(
            linear.unsqueeze(-4).shape,
            (ev.numel(), 1, 1, 1),
            (1,) * 4 if illumination is None else illumination.unsqueeze(-4).shape,
        )
        g = _generator(seed, generator, image.device)
        normal = torch.randn(shape, generator=g, device=image.device, dtype=image.dtype)
    return _expose(linear, ev, -4, illumination, normal, response, gamma, full_well, read_noise, quantize)


def simulate_stereo_exposures(
    pair: torch.Tensor,
    evs,
    *,
    illumination: torch.Tensor | None = None,
    same_noise: bool = False,
    linear_input: bool = False,
    response: Response = "srgb",
    gamma: float = 2.2,
    noise: bool = True,
    full_well: float = DEFAULT_FULL_WELL,
    read_noise: float = DEFAULT_READ_NOISE,
    quantize: bool = True,
    seed: int = 0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """A multi-exposure stereo stack: pair ``(*, 2, 3, H, W)`` -> ``(*, N, 2, 3, H, W)``.

    The camera model of :func:`simulate_exposures` on both views. ``illumination`` is
    ``(*, 2, 1, H, W)`` (one field per view: the right view's field must be the left one moved to
    the matching scene points, see :func:`mestereo.data.lighting.stereo_illumination`) or
    ``(*, 1, 1, H, W)`` for one field on both. The views get independent noise unless
    ``same_noise=True`` (the same standard-normal draw for both, scaled by each view's own signal).

    Example:
        >>> pair = torch.rand(1, 2, 3, 8, 10)
        >>> simulate_stereo_exposures(pair, (-1.0, 0.0, 1.0)).shape
        torch.Size([1, 3, 2, 3, 8, 10])
    """
    _check_image(pair, "pair", linear_input, 4)
    ev = _check_evs(evs, pair)
    if illumination is not None:
        _check_illumination(illumination, pair, 2)
    linear = pair if linear_input else kornia.color.rgb_to_linear_rgb(pair)
    normal = None
    if noise:
        shape = list(torch.broadcast_shapes(
            linear.unsqueeze(-5).shape,
            (ev.numel(), 1, 1, 1, 1),
            (1,) * 5 if illumination is None else illumination.unsqueeze(-5).shape,
        ))
        if same_noise:
            shape[-4] = 1
        g = _generator(seed, generator, pair.device)
        normal = torch.randn(shape, generator=g, device=pair.device, dtype=pair.dtype)
    return _expose(linear, ev, -5, illumination, normal, response, gamma, full_well, read_noise, quantize)


class SimulateExposures(nn.Module):
    """Module form of :func:`simulate_exposures`; every call draws fresh noise from its own seeded generator.

    Example:
        >>> sim = SimulateExposures((-2.0, 0.0, 2.0), quantize=False)
        >>> sim(torch.rand(1, 3, 8, 10)).shape
        torch.Size([1, 3, 3, 8, 10])
    """

    def __init__(
        self,
        evs,
        *,
        linear_input: bool = False,
        response: Response = "srgb",
        gamma: float = 2.2,
        noise: bool = True,
        full_well: float = DEFAULT_FULL_WELL,
        read_noise: float = DEFAULT_READ_NOISE,
        quantize: bool = True,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.register_buffer("evs", _check_evs(evs, torch.zeros(())), persistent=False)
        self.options = dict(linear_input=linear_input, response=response, gamma=gamma, noise=noise,
                            full_well=full_well, read_noise=read_noise, quantize=quantize)
        self.seed = int(seed)
        self._generators: dict[str, torch.Generator] = {}

    def _generator_for(self, device: torch.device) -> torch.Generator:
        key = str(device)
        if key not in self._generators:
            self._generators[key] = torch.Generator(device=device).manual_seed(self.seed)
        return self._generators[key]

    def forward(self, image: torch.Tensor, illumination: torch.Tensor | None = None) -> torch.Tensor:
        return simulate_exposures(image, self.evs, illumination=illumination,
                                  generator=self._generator_for(image.device), **self.options)


class SimulateStereoExposures(SimulateExposures):
    """Module form of :func:`simulate_stereo_exposures`: pair ``(*, 2, 3, H, W)`` -> ``(*, N, 2, 3, H, W)``.

    Example:
        >>> sim = SimulateStereoExposures((-1.0, 1.0), same_noise=True)
        >>> sim(torch.rand(2, 2, 3, 8, 10)).shape
        torch.Size([2, 2, 2, 3, 8, 10])
    """

    def __init__(self, evs, *, same_noise: bool = False, **options) -> None:
        super().__init__(evs, **options)
        self.same_noise = same_noise

    def forward(self, pair: torch.Tensor, illumination: torch.Tensor | None = None) -> torch.Tensor:
        return simulate_stereo_exposures(pair, self.evs, illumination=illumination, same_noise=self.same_noise,
                                         generator=self._generator_for(pair.device), **self.options)
