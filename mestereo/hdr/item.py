"""The HDR half of 3D HDR content for a data item: the left view's radiance map, and the files beside the depth."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch
from torch import nn

from mestereo.hdr.calibrate import calibrate_debevec
from mestereo.hdr.exr import have_openexr, write_exr
from mestereo.hdr.merge import HDRMerge
from mestereo.hdr.rgbe import write_hdr
from mestereo.hdr.times import item_times
from mestereo.hdr.tonemap import tonemap_reinhard
from mestereo.image import to_unit_float, write_png

STEM = "fused_radiance"


def radiance_map(
    images: torch.Tensor,
    times,
    response: torch.Tensor | None = None,
    method: str = "debevec",
    samples: int = 70,
    smoothness: float = 10.0,
    learnable: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Radiance map ``(3, H, W)`` of one view's bracket ``(N, 3, H, W)`` in [0, 1], and the response ``(256, 3)`` used.

    The images are read as 8-bit levels; without a ``response`` one is recovered from them
    (:func:`~mestereo.hdr.calibrate_debevec` with ``samples``, ``smoothness``), then merged with
    ``method`` by ``HDRMerge(response, method, learnable)`` (:class:`~mestereo.hdr.HDRMerge`; nothing
    trains it here, so ``learnable`` only makes the response increasing, steps of at least 1e-4 in log).
    ``times`` ``(N,)`` in seconds.

    Example:
        >>> radiance, response = radiance_map(torch.rand(3, 3, 20, 30), [0.25, 1.0, 4.0])
        >>> radiance.shape, response.shape
        (torch.Size([3, 20, 30]), torch.Size([256, 3]))
    """
    if not isinstance(images, torch.Tensor) or images.ndim != 4 or images.shape[1] != 3:
        got = tuple(images.shape) if isinstance(images, torch.Tensor) else type(images).__name__
        raise ValueError(f"images must have shape (N, 3, H, W), got {got}")
    levels = torch.round(images.detach().clamp(0, 1) * 255).to(torch.uint8)
    if response is None:
        response = calibrate_debevec(levels, times, samples, smoothness)
    with torch.no_grad():
        radiance = HDRMerge(response, method=method, learnable=learnable)(to_unit_float(levels)[None], times)[0]
    return radiance, response


def radiance_from_item(item: Mapping, view: int = 0, **options) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`radiance_map` of one view of an item: its ``stereo`` ``(N, 2, 3, H, W)`` and its times.

    The times are ``item["times"]``, else ``2^EV`` of ``item["evs"]``; ``options`` go to
    :func:`radiance_map` (``response``, ``method``, ``samples``, ``smoothness``, ``learnable``).

    Example:
        >>> item = {"stereo": torch.rand(3, 2, 3, 20, 30), "evs": [-2.0, 0.0, 2.0]}
        >>> radiance, response = radiance_from_item(item)
        >>> radiance.shape, response.shape
        (torch.Size([3, 20, 30]), torch.Size([256, 3]))
    """
    stack = item["stereo"]
    if stack.ndim != 5 or stack.shape[1] != 2 or stack.shape[2] != 3:
        raise ValueError(f"item['stereo'] must have shape (N, 2, 3, H, W), got {tuple(stack.shape)}")
    return radiance_map(stack[:, view], item_times(item), **options)


def save_radiance(
    folder: str | Path,
    radiance: torch.Tensor,
    stem: str = STEM,
    exr: bool | None = None,
    tonemap: nn.Module | None = None,
) -> list[Path]:
    """Write ``stem.hdr``, ``stem.exr`` (when ``openexr`` is installed, or ``exr=True``) and a tone-mapped ``stem.png``.

    ``tonemap`` maps ``(1, 3, H, W)`` radiance to sRGB in [0, 1] for the PNG (e.g. a
    :class:`~mestereo.hdr.ReinhardTonemap`); ``None``: :func:`~mestereo.hdr.tonemap_reinhard`'s defaults.
    Returns the paths written. ``exr=True`` without the package raises an ``ImportError`` saying how to install it.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [write_hdr(folder / f"{stem}.hdr", radiance)]
    if exr or (exr is None and have_openexr()):
        paths.append(write_exr(folder / f"{stem}.exr", radiance))
    preview = (tonemap_reinhard if tonemap is None else tonemap)(radiance[None].float())[0]
    png = np.round(preview.permute(1, 2, 0).cpu().numpy() * 255).astype(np.uint8)
    paths.append(write_png(folder / f"{stem}.png", png))
    return paths
