"""Large captures in bounded memory: the peak-memory estimate, and stereo matching in overlapping tiles.

A backend's peak memory grows with the pixels it matches at once. :func:`peak_bytes` estimates it
before a scene runs; ``mestereo infer`` refuses a scene above ``infer.max_megapixels`` with that
estimate and the way out, or, with ``infer.tile=true``, runs its backend through :class:`TiledStereo`
in windows of at most ``infer.max_megapixels`` each.

:class:`TiledStereo` cuts the pair into cores and runs the backend on each core grown by ``overlap``
pixels on every side (clipped at the image), so that a left pixel of the core sees its match up to
``overlap`` pixels to its left in the right view: give an overlap of at least the backend's largest
disparity. The windows are blended in their overlaps, each with a weight that ramps up from its
window's inner edge (where its pixels lack their matches or their context) to 1 at its core. Where the
windows agree the blend gives exactly their value. ``strips=True`` cuts full-width rows only, for
matchers such as SGBM whose search range depends on the image width.
"""

from __future__ import annotations

import ctypes
import math

import torch
from torch import nn

from mestereo.errors import UserError
from mestereo.models.scaled import ScaledStereo
from mestereo.pipeline import StereoFusionPipeline
from mestereo.stereo.sgbm import SGBMStereo

#: Peak bytes per pixel and exposure of ``mestereo infer`` with a backend (peak resident memory of the
#: whole command, measured by benchmarks/test_memory_bench.py at 1000x1500 with three exposures);
#: other backends: the network's.
BYTES_PER_PIXEL = {"du2cnn": 329.0, "du2cnn_guided": 529.0, "sgbm": 265.0}

#: Rows of context above and below each SGBM strip: full-width strips hold every match, and with 64 rows
#: about 99 % of the pixels away from the seams come out as without strips (SGBM's paths run further).
STRIP_OVERLAP = 64


def peak_bytes(height: int, width: int, exposures: int, backend: str) -> float:
    """The estimated peak memory (bytes) of matching and fusing a stack of ``exposures`` pairs of
    ``height x width`` pixels in one piece with ``backend`` (a ``backend=`` choice).

    Example:
        >>> round(peak_bytes(1000, 1500, 3, "du2cnn") / 1e9, 2)
        1.48
    """
    per_pixel = BYTES_PER_PIXEL.get(backend, BYTES_PER_PIXEL["du2cnn"])
    return per_pixel * height * width * exposures


def _starts(size: int, core: int) -> list[int]:
    return list(range(0, size, core))


def _ramp(size: int, start: int, stop: int, lo: int, hi: int, like: torch.Tensor) -> torch.Tensor:
    """Weights along one axis of the window ``[lo, hi)`` around the core ``[start, stop)``: 1 on the core
    and at the image's own borders, rising from about 0 at an inner window edge to 1 at the core."""
    x = torch.arange(lo, hi, device=like.device, dtype=like.dtype)
    w = torch.ones_like(x)
    if lo > 0:
        w = torch.minimum(w, ((x - lo + 0.5) / max(start - lo, 1)).clamp(max=1))
    if hi < size:
        w = torch.minimum(w, ((hi - x - 0.5) / max(hi - stop, 1)).clamp(max=1))
    return w


class TiledStereo(nn.Module):
    """A stereo backend run in overlapping tiles: pair ``(B, 2, 3, H, W)`` -> disparity ``(B, 1, H, W)``.

    Args:
        backend: any module mapping a pair ``(B, 2, 3, h, w)`` to a disparity ``(B, 1, h, w)`` (NaN holes
            allowed).
        core: ``(height, width)`` of the tiles' cores; ``strips=True`` uses the full width.
        overlap: pixels each window extends beyond its core on every side (at least the largest
            disparity, so that every core pixel sees its match).
        strips: full-width strips (for SGBM) instead of tiles.

    Example:
        >>> class Pointwise(nn.Module):
        ...     def forward(self, pair):
        ...         return (pair[:, 0] - pair[:, 1]).abs().sum(1, keepdim=True)
        >>> pair = torch.rand(1, 2, 3, 40, 50)
        >>> bool((TiledStereo(Pointwise(), (16, 16), 8)(pair) == Pointwise()(pair)).all())
        True
    """

    def __init__(self, backend: nn.Module, core: tuple[int, int], overlap: int, strips: bool = False) -> None:
        super().__init__()
        if not isinstance(backend, nn.Module):
            raise TypeError(f"backend must be an nn.Module, got {type(backend).__name__}")
        if len(core) != 2 or min(core) < 1:
            raise ValueError(f"core must be (height, width) >= 1, got {tuple(core)}")
        if isinstance(overlap, bool) or not isinstance(overlap, int) or overlap < 0:
            raise ValueError(f"overlap must be an integer >= 0, got {overlap!r}")
        self.backend = backend
        self.core = (int(core[0]), int(core[1]))
        self.overlap = overlap
        self.strips = bool(strips)

    def forward(self, pair: torch.Tensor) -> torch.Tensor:
        h, w = pair.shape[-2:]
        core_h, core_w = self.core[0], (w if self.strips else self.core[1])
        ov = self.overlap
        fused = None
        total = None
        for y0 in _starts(h, core_h):
            y1 = min(y0 + core_h, h)
            ya, yb = max(0, y0 - ov), min(h, y1 + ov)
            for x0 in _starts(w, core_w):
                x1 = min(x0 + core_w, w)
                xa, xb = max(0, x0 - ov), min(w, x1 + ov)
                tile = self.backend(pair[..., ya:yb, xa:xb])
                weight = _ramp(h, y0, y1, ya, yb, tile)[:, None] * _ramp(w, x0, x1, xa, xb, tile)[None]
                if fused is None:
                    fused = tile.new_full((*tile.shape[:2], h, w), math.nan)
                    total = torch.zeros_like(fused)
                window = (..., slice(ya, yb), slice(xa, xb))
                weight = torch.where(tile.isfinite(), weight, torch.zeros_like(weight))
                before, seen = fused[window], total[window] + weight
                # a running weighted mean: old + share * (new - old), exact where the windows agree
                share = torch.where(seen > 0, weight / seen.clamp_min(1e-12), torch.zeros_like(seen))
                merged = torch.where(before.isfinite(), before + share * (tile - before), tile)
                fused[window] = torch.where(weight > 0, merged, before)
                total[window] = seen
        return fused

    def extra_repr(self) -> str:
        return f"core={self.core}, overlap={self.overlap}, strips={self.strips}"


#: glibc's ``M_MMAP_THRESHOLD``: allocations from this size on get pages of their own.
_MMAP_THRESHOLD, _ONE_MIB = -3, 1 << 20


def return_freed_memory() -> bool:
    """Let the memory of each finished window go back to the system (glibc only; ``False`` elsewhere).

    glibc raises its mmap threshold each time a large block is freed, so the windows' later blocks come
    from the heap, which keeps what they free: the peak then grows with the windows run, not with one.
    A fixed threshold of 1 MiB keeps it at one window's (measured: 0.22 GB instead of 0.54 GB for the
    network on a 1000 x 1500 stack in 0.5 Mpx windows).
    """
    try:
        return bool(ctypes.CDLL(None).mallopt(_MMAP_THRESHOLD, _ONE_MIB))
    except (AttributeError, OSError):
        return False


def tiled_core(max_pixels: float, width: int, overlap: int, strips: bool) -> tuple[int, int]:
    """The largest core whose window (core plus ``overlap`` on every side) holds at most ``max_pixels``
    pixels: full-width rows for ``strips``, else squares; at least 16 px a side.

    Example:
        >>> tiled_core(1e6, 1500, 100, strips=True)
        (466, 1500)
    """
    if strips:
        return max(16, int(max_pixels // width) - 2 * overlap), width
    side = max(16, int(math.sqrt(max_pixels)) - 2 * overlap)
    return side, side


def fit_to_memory(pipeline: nn.Module, item: dict, settings, backend: str) -> nn.Module:
    """``pipeline`` as it is when the item's images fit ``settings.max_megapixels`` (or it is null), else
    with its backend in tiles (``settings.tile``: SGBM in full-width strips with :data:`STRIP_OVERLAP` rows
    of overlap, any other backend in tiles of ``settings.tile_overlap`` pixels of overlap); a
    :class:`~mestereo.errors.UserError` with the
    estimated peak memory and the way out when tiling is off."""
    limit = settings.get("max_megapixels")
    n, _, _, h, w = item["stereo"].shape
    if limit is None or h * w <= float(limit) * 1e6:
        return pipeline
    if not settings.get("tile", False):
        # every SGBM preset (sgbm_wls, sgbm_filled) holds what plain SGBM holds, not a network's volumes
        need = peak_bytes(h, w, n, "sgbm" if isinstance(pipeline.backend, SGBMStereo) else backend) / 1e9
        raise UserError(f"scene {item.get('name', '?')}: {w}x{h} images ({h * w / 1e6:.1f} Mpx, {n} exposures) "
                        f"need about {need:.1f} GB with backend={backend}, more than infer.max_megapixels={limit} "
                        "allows: run them in tiles (infer.tile=true) or raise infer.max_megapixels")
    backend = pipeline.backend
    strips = isinstance(backend, SGBMStereo)
    overlap = STRIP_OVERLAP if strips else int(settings.get("tile_overlap", 160))
    # the smallest window (a 16 px core and its overlap, within the image): a limit below it cannot be kept
    rows = min(h, 16 + 2 * overlap)
    smallest = rows * (w if strips else min(w, 16 + 2 * overlap))
    if smallest > float(limit) * 1e6:
        key = f"its overlap of {overlap} rows" if strips else f"infer.tile_overlap={overlap} px on each side"
        raise UserError(f"infer.max_megapixels={limit} is below the smallest window infer.tile can run here "
                        f"({smallest / 1e6:.3g} Mpx: a 16 px core and {key}): raise infer.max_megapixels to at "
                        f"least {smallest / 1e6:.3g}" + ("" if strips else " or lower infer.tile_overlap (it must "
                                                          "reach the largest disparity)"))
    return_freed_memory()
    core = tiled_core(float(limit) * 1e6, w, overlap, strips)
    if isinstance(backend, ScaledStereo):
        # the size a network runs at follows from the whole image (its width sets the disparity range):
        # scale the whole image, then tile what the network sees
        tiled = ScaledStereo(TiledStereo(backend.net, core, overlap), backend.scale, backend.width, backend.reach)
    else:
        tiled = TiledStereo(backend, core, overlap, strips=strips)
    right = getattr(backend, "right_matcher", None)
    if right is not None:  # the backend's own matcher for the right view (SGBM): in strips too
        tiled.right_matcher = TiledStereo(right, tiled_core(float(limit) * 1e6, w, STRIP_OVERLAP, True), STRIP_OVERLAP,
                                          strips=True)
    return StereoFusionPipeline(tiled, pipeline.fusion).train(pipeline.training)
