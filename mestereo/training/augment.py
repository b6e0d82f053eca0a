"""Multi-exposure augmentation of training items that keeps the stereo geometry valid.

Each item (``{"stereo": (N, 2, 3, H, W), "disparity": (1, H, W), ...}``) is changed by a random draw
that depends only on ``(seed, epoch, index)``: the same sample gets the same augmentation whichever
process (or DataLoader worker) loads it, which makes resumed and distributed runs exact.

- exposures: a random subset of ``exposures`` of the N (kept darkest first);
- re-exposure: every recorded image is linearised (inverse sRGB), scaled by ``2**(offset + jitter_k)``
  (one EV offset per item, a small jitter per exposure), given fresh Poisson-Gaussian noise and a
  random camera response, and quantised (:func:`mestereo.data.simulate_stereo_exposures`);
- crop: one window for both views and all exposures; left pixels whose match falls outside the
  cropped right view lose their ground truth, unless ``keep_border`` (then only the item's own NaNs
  stay: with procedural items rendered with a ``margin`` the match is in the right camera's field,
  just left of the crop, and the ground truth is exact);
- vertical flip: both views and the ground truth, upside down (rows stay aligned, disparities unchanged);
- horizontal flip: both views mirrored AND swapped, so the new left view is the old right one. Its
  ground truth is the right view's disparity, so this flip is done only for items that carry
  ``"disparity_right"`` (Middlebury 2014 ``disp1``, SceneFlow right); others get vertical flips only;
- right view only (after the crop, the same draw for every exposure; the ground truth is kept, so the
  network learns to match despite them): a sub-pixel vertical shift (a rectification error), a Gaussian
  blur, a colour jitter (gain per channel, contrast, brightness), an eraser box filled with the image's
  mean colour (a region with no match), Gaussian noise. Each has its own probability, 0 by default;
  a feature that is off draws nothing, so the other draws stay as they were.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import kornia
import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

from mestereo.data.exposure import simulate_stereo_exposures

RESPONSES = ("srgb", "gamma", "filmic")
PROBABILITIES = ("vflip", "hflip", "right_vshift", "right_blur", "right_color", "right_eraser", "right_noise")
RANGES = ("right_blur_sigma", "right_gain", "right_contrast", "right_eraser_size")


@dataclass(frozen=True)
class AugmentSettings:
    """What :class:`AugmentedStereo` does (``conf/train/*.yaml``, ``train.augment``).

    Attributes:
        crop: ``(height, width)`` of the random crop, or ``None`` for the full image.
        exposures: how many exposures each item keeps (``None``: all).
        ev_offset: largest EV offset applied to a whole item (uniform in ``[-ev_offset, ev_offset]``).
        ev_jitter: largest extra EV offset per exposure.
        responses: camera responses drawn from; empty: no re-exposure at all.
        noise: add fresh sensor noise when re-exposing.
        vflip: probability of a vertical flip.
        hflip: probability of a horizontal flip with a view swap (only items with ``disparity_right``).
        keep_border: keep the ground truth of left pixels whose match falls left of the cropped right view.
        right_vshift, right_vshift_max: probability of a vertical shift of the right view, uniform in
            ``[-max, max]`` pixels (bilinear, border replicated).
        right_blur, right_blur_sigma: probability of a Gaussian blur of the right view, sigma uniform in
            the range (pixels).
        right_color, right_gain, right_contrast, right_brightness: probability of a colour jitter of the
            right view: a gain per channel and a contrast (about the image's mean) uniform in their
            ranges, a brightness offset uniform in ``[-right_brightness, right_brightness]``.
        right_eraser, right_eraser_size: probability of an eraser box on the right view, its sides uniform
            in the range times the image's height and width, filled with the image's mean colour.
        right_noise, right_noise_sigma: probability of Gaussian noise of that sigma on the right view.
    """

    crop: tuple[int, int] | None = None
    exposures: int | None = None
    ev_offset: float = 1.0
    ev_jitter: float = 0.25
    responses: tuple[str, ...] = RESPONSES
    noise: bool = True
    vflip: float = 0.5
    hflip: float = 0.5
    keep_border: bool = False
    right_vshift: float = 0.0
    right_vshift_max: float = 1.0
    right_blur: float = 0.0
    right_blur_sigma: tuple[float, float] = (0.2, 1.0)
    right_color: float = 0.0
    right_gain: tuple[float, float] = (0.8, 1.2)
    right_contrast: tuple[float, float] = (0.8, 1.2)
    right_brightness: float = 0.05
    right_eraser: float = 0.0
    right_eraser_size: tuple[float, float] = (0.15, 0.3)
    right_noise: float = 0.0
    right_noise_sigma: float = 0.02

    @classmethod
    def create(cls, options: Mapping | None = None, **keys: Any) -> AugmentSettings:
        """The settings from a mapping and/or keywords (``train.augment``, a ``_target_`` node), checked."""
        options = {**dict(options or {}), **keys}
        unknown = sorted(set(options) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"unknown augmentation options {unknown}; known: {sorted(cls.__dataclass_fields__)}")
        if options.get("crop") is not None:
            crop = tuple(int(c) for c in options["crop"])
            if len(crop) != 2 or min(crop) < 1:
                raise ValueError(f"crop must be [height, width] with positive sizes, got {options['crop']}")
            options["crop"] = crop
        responses = tuple(options.get("responses", RESPONSES) or ())
        bad = [r for r in responses if r not in RESPONSES]
        if bad:
            raise ValueError(f"responses must be among {RESPONSES}, got {bad}")
        options["responses"] = responses
        for key in PROBABILITIES:
            if key in options and not 0 <= float(options[key]) <= 1:
                raise ValueError(f"{key} is a probability in [0, 1], got {options[key]}")
        for key in RANGES:
            if key in options:
                low, high = (float(v) for v in options[key])
                if not 0 <= low <= high:
                    raise ValueError(f"{key} must be [low, high] with 0 <= low <= high, got {options[key]}")
                options[key] = (low, high)
        if "right_blur_sigma" in options and not options["right_blur_sigma"][0] > 0:
            raise ValueError(f"right_blur_sigma must be above 0, got {options['right_blur_sigma']}")
        if "right_eraser_size" in options and not options["right_eraser_size"][1] <= 1:
            raise ValueError(f"right_eraser_size is a share of the image, at most 1, got "
                             f"{options['right_eraser_size']}")
        for key in ("right_vshift_max", "right_brightness", "right_noise_sigma"):
            if key in options and not float(options[key]) >= 0:
                raise ValueError(f"{key} must be >= 0, got {options[key]}")
        if options.get("exposures") is not None and int(options["exposures"]) < 1:
            raise ValueError(f"exposures must be >= 1, got {options['exposures']}")
        return cls(**options)


def sample_generator(seed: int, epoch: int, index: int) -> torch.Generator:
    """The generator of one sample's augmentation: a pure function of ``(seed, epoch, index)``."""
    return torch.Generator().manual_seed((int(seed) * 1_000_003 + int(epoch)) * 1_000_033 + int(index))


def _uniform(g: torch.Generator, low: float, high: float, size: int = 1) -> torch.Tensor:
    return torch.rand(size, generator=g, dtype=torch.float64) * (high - low) + low


def reexpose(stack: torch.Tensor, evs: torch.Tensor, response: str, noise: bool, seed: int) -> torch.Tensor:
    """Re-expose a recorded stack ``(N, 2, 3, H, W)``: exposure ``k`` linearised, scaled by ``2**evs[k]``,
    noised, through ``response``, quantised."""
    linear = kornia.color.rgb_to_linear_rgb(stack)
    out = [
        simulate_stereo_exposures(linear[k], (float(evs[k]),), linear_input=True, response=response,
                                  noise=noise, seed=seed + k)[0]
        for k in range(stack.shape[0])
    ]
    return torch.stack(out)


def crop_item(stereo: torch.Tensor, disparity: torch.Tensor, top: int, left: int, height: int, width: int,
              keep_border: bool = False):
    """Crop a stack and its left ground truth to one window; a left pixel whose match ``x - d`` falls
    left of the window (outside the cropped right view) becomes unknown (NaN), unless ``keep_border``."""
    stereo = stereo[..., top : top + height, left : left + width]
    disparity = disparity[..., top : top + height, left : left + width]
    if not keep_border:
        x = torch.arange(width, dtype=disparity.dtype).view(1, 1, width)
        disparity = torch.where(x - disparity >= 0, disparity, torch.nan)
    return stereo.contiguous(), disparity.contiguous()


def _gaussian_blur(images: torch.Tensor, sigma: float) -> torch.Tensor:
    """Gaussian blur of ``(N, C, H, W)`` (6 sigma wide, the border replicated): Kornia's kernel, applied as two
    1-D convolutions (on a CPU several times faster here than ``kornia.filters.gaussian_blur2d``, same result)."""
    radius = math.ceil(3 * sigma)
    kernel = kornia.filters.get_gaussian_kernel1d(2 * radius + 1, sigma).to(images.dtype).view(-1)
    n, c, h, w = images.shape
    flat = F.pad(images.reshape(n * c, 1, h, w), (radius,) * 4, mode="replicate")
    flat = F.conv2d(F.conv2d(flat, kernel.view(1, 1, 1, -1)), kernel.view(1, 1, -1, 1))
    return flat.view(n, c, h, w)


def _happens(g: torch.Generator, probability: float) -> bool:
    """A coin of this probability; a probability of 0 draws nothing (the other draws stay as they were)."""
    return probability > 0 and float(torch.rand(1, generator=g)) < probability


def augment_right(stereo: torch.Tensor, settings: AugmentSettings, g: torch.Generator) -> torch.Tensor:
    """The right-view-only augmentations of ``settings`` on a stack ``(N, 2, 3, H, W)``, drawn from ``g``;
    the left views are returned untouched. One draw for all exposures (the same camera)."""
    right = stereo[:, 1]
    n, _, h, w = right.shape
    if _happens(g, settings.right_vshift):
        dy = float(_uniform(g, -settings.right_vshift_max, settings.right_vshift_max))
        shift = torch.tensor([[0.0, dy]], dtype=right.dtype).expand(n, 2)
        right = kornia.geometry.transform.translate(right, shift, mode="bilinear", padding_mode="border")
    if _happens(g, settings.right_blur):
        sigma = float(_uniform(g, *settings.right_blur_sigma))
        right = _gaussian_blur(right, sigma)
    if _happens(g, settings.right_color):
        gain = _uniform(g, *settings.right_gain, 3).to(right.dtype).view(1, 3, 1, 1)
        contrast = float(_uniform(g, *settings.right_contrast))
        brightness = float(_uniform(g, -settings.right_brightness, settings.right_brightness))
        right = right * gain
        mean = right.mean(dim=(1, 2, 3), keepdim=True)
        right = (right - mean) * contrast + mean + brightness
    if _happens(g, settings.right_eraser):
        share = _uniform(g, *settings.right_eraser_size, 2)
        bh, bw = max(1, round(float(share[0]) * h)), max(1, round(float(share[1]) * w))
        top = int(torch.randint(h - bh + 1, (1,), generator=g))
        left = int(torch.randint(w - bw + 1, (1,), generator=g))
        right = right.clone()
        right[..., top : top + bh, left : left + bw] = right.mean(dim=(2, 3), keepdim=True)
    if _happens(g, settings.right_noise):
        right = right + settings.right_noise_sigma * torch.randn(right.shape, generator=g).to(right.dtype)
    return torch.stack([stereo[:, 0], right], dim=1)


def augment_item(item: Mapping, settings: AugmentSettings, g: torch.Generator) -> dict:
    """One random augmentation of ``item`` drawn from ``g`` (see the module docstring)."""
    stereo = item["stereo"].float()
    disparity = item["disparity"].float()
    right = item.get("disparity_right")
    n = stereo.shape[0]
    if settings.exposures is not None and settings.exposures < n:
        keep = torch.randperm(n, generator=g)[: settings.exposures].sort().values
        stereo = stereo[keep]
    if settings.responses:
        evs = _uniform(g, -settings.ev_offset, settings.ev_offset) + _uniform(
            g, -settings.ev_jitter, settings.ev_jitter, stereo.shape[0])
        response = settings.responses[int(torch.randint(len(settings.responses), (1,), generator=g))]
        noise_seed = int(torch.randint(2**31 - 1, (1,), generator=g))
        stereo = reexpose(stereo, evs, response, settings.noise, noise_seed)
    if right is not None and float(torch.rand(1, generator=g)) < settings.hflip:
        # mirrored and swapped: the old right view is the new left reference; disparities stay positive
        stereo = stereo.flip(-1)[:, [1, 0]]
        disparity, right = right.float().flip(-1), disparity.flip(-1)
    if float(torch.rand(1, generator=g)) < settings.vflip:
        stereo, disparity = stereo.flip(-2), disparity.flip(-2)
    if settings.crop is not None:
        height, width = settings.crop
        h, w = stereo.shape[-2:]
        if height > h or width > w:
            raise ValueError(f"augment.crop {height}x{width} is larger than the images ({h}x{w})")
        top = int(torch.randint(h - height + 1, (1,), generator=g))
        left = int(torch.randint(w - width + 1, (1,), generator=g))
        stereo, disparity = crop_item(stereo, disparity, top, left, height, width, settings.keep_border)
    stereo = augment_right(stereo, settings, g)
    return {"stereo": stereo.clamp(0, 1), "disparity": disparity, "name": str(item.get("name", ""))}


class AugmentedStereo(Dataset):
    """A data set of stereo items, augmented: ``dataset[(index, epoch)]`` is item ``index`` with the
    augmentation drawn for ``(seed, epoch, index)``; ``dataset[index]`` means epoch 0.

    Args:
        dataset: items with ``stereo`` ``(N, 2, 3, H, W)`` and ``disparity`` ``(1, H, W)``.
        settings: the augmentation (:class:`AugmentSettings` or its options as a mapping).
        seed: the run's seed.
        enabled: ``False`` gives the items unchanged (validation), cropped when ``settings.crop`` is set.

    Example:
        >>> from mestereo.data.procedural import ProceduralStereo
        >>> ds = AugmentedStereo(ProceduralStereo(length=2, height=40, width=56), {"crop": [32, 48], "exposures": 2})
        >>> ds[(1, 3)]["stereo"].shape
        torch.Size([2, 2, 3, 32, 48])
    """

    def __init__(self, dataset: Dataset, settings: AugmentSettings | Mapping | None = None, seed: int = 0,
                 enabled: bool = True) -> None:
        self.dataset = dataset
        self.settings = settings if isinstance(settings, AugmentSettings) else AugmentSettings.create(settings)
        self.seed = int(seed)
        self.enabled = enabled

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key: int | Sequence[int]) -> dict:
        index, epoch = (key, 0) if isinstance(key, int) else (int(key[0]), int(key[1]))
        item = self.dataset[index]
        if not self.enabled:
            plain = AugmentSettings(crop=self.settings.crop, exposures=None, responses=(), vflip=0.0, hflip=0.0,
                                    keep_border=self.settings.keep_border)
            return augment_item(item, plain, sample_generator(self.seed, 0, index))
        return augment_item(item, self.settings, sample_generator(self.seed, epoch, index))


def collate(items: Sequence[Mapping]) -> dict:
    """A batch: ``stereo`` ``(B, N, 2, 3, H, W)``, ``disparity`` ``(B, 1, H, W)``, ``name`` list."""
    return {
        "stereo": torch.stack([i["stereo"] for i in items]),
        "disparity": torch.stack([i["disparity"] for i in items]),
        "name": [i["name"] for i in items],
    }
