"""Pictures for the apps: colour-mapped disparities, grey weight maps, an overview grid (written by
:func:`mestereo.image.write_png`).

Only numpy, torch, scikit-image and Pillow (no OpenCV): the colour map is a piecewise-linear rainbow (dark blue -> cyan
-> green -> yellow -> red -> dark red, perceptually ordered like the usual "turbo" maps), NaN shows
black, so holes stand out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

# (position in [0, 1], R, G, B) of the colour map's anchors
_ANCHORS = np.array(
    [
        (0.00, 0.19, 0.07, 0.23),
        (0.10, 0.27, 0.36, 0.83),
        (0.20, 0.16, 0.62, 0.99),
        (0.30, 0.10, 0.85, 0.80),
        (0.40, 0.30, 0.98, 0.50),
        (0.50, 0.64, 0.99, 0.24),
        (0.60, 0.91, 0.85, 0.22),
        (0.70, 0.99, 0.63, 0.19),
        (0.80, 0.94, 0.38, 0.08),
        (0.90, 0.78, 0.18, 0.02),
        (1.00, 0.48, 0.02, 0.01),
    ]
)


def to_numpy(x: torch.Tensor | np.ndarray) -> np.ndarray:
    """A CPU numpy array; a tensor's leading size-1 dimensions are dropped."""
    if isinstance(x, torch.Tensor):
        x = x.detach().to("cpu", torch.float32).numpy()
    x = np.asarray(x)
    while x.ndim > 2 and x.shape[0] == 1:
        x = x[0]
    return x


def colormap(values: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] (clipped) to RGB float in [0, 1]: shape ``(...)`` -> ``(..., 3)``; NaN -> black.

    Example:
        >>> colormap(np.array([0.0, 1.0, np.nan])).round(2).tolist()
        [[0.19, 0.07, 0.23], [0.48, 0.02, 0.01], [0.0, 0.0, 0.0]]
    """
    values = np.asarray(values, dtype=np.float64)
    t = np.clip(np.nan_to_num(values, nan=0.0), 0.0, 1.0)
    rgb = np.stack([np.interp(t, _ANCHORS[:, 0], _ANCHORS[:, c]) for c in (1, 2, 3)], axis=-1)
    rgb[~np.isfinite(values)] = 0.0
    return rgb


def disparity_range(*maps: torch.Tensor | np.ndarray | None, percentile: float = 0.0) -> tuple[float, float]:
    """A shared colour scale: the [p, 100-p] percentiles of the finite values of ``maps`` (the first
    map that has any; pass the ground truth first so every map uses its scale)."""
    for m in maps:
        if m is None:
            continue
        v = to_numpy(m)
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = np.percentile(v, [percentile, 100.0 - percentile])
            return float(lo), float(max(hi, lo + 1e-6))
    return 0.0, 1.0


def colorize(disparity: torch.Tensor | np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """A disparity ``(H, W)`` or ``(1, H, W)`` -> RGB uint8 ``(H, W, 3)``: ``vmin`` dark blue, ``vmax`` dark
    red, NaN black."""
    d = to_numpy(disparity)
    return to_uint8(colormap((d - vmin) / max(vmax - vmin, 1e-12)))


def grey(image: torch.Tensor | np.ndarray) -> np.ndarray:
    """A weight map in [0, 1], ``(H, W)`` or ``(1, H, W)`` -> grey RGB uint8 ``(H, W, 3)``, NaN black."""
    w = np.nan_to_num(to_numpy(image), nan=0.0)
    return np.repeat(to_uint8(w)[..., None], 3, axis=-1)


def rgb(image: torch.Tensor | np.ndarray) -> np.ndarray:
    """An image ``(3, H, W)`` float in [0, 1] -> RGB uint8 ``(H, W, 3)``."""
    return to_uint8(np.moveaxis(to_numpy(image), 0, -1))


def to_uint8(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, 0.0, 1.0) * 255.0).astype(np.uint8)


def shrink(tile: np.ndarray, width: int) -> np.ndarray:
    """Downscale an RGB uint8 tile to at most ``width`` pixels wide (area average).

    Pillow's box filter: each output pixel the mean of the input pixels whose centres its area covers,
    computed on the bytes (five times as fast as a float ``area`` resize of the tile).
    """
    h, w = tile.shape[:2]
    if w <= width:
        return tile
    size = (width, max(1, round(h * width / w)))
    return np.asarray(Image.fromarray(np.ascontiguousarray(tile, dtype=np.uint8)).resize(size, Image.Resampling.BOX))


def label(tile: np.ndarray, text: str) -> np.ndarray:
    """Write ``text`` in the top-left corner of an RGB uint8 tile (white on a dark box).

    Pillow draws it (scikit-image depends on it), so pictures need no OpenCV.
    """
    picture = Image.fromarray(np.ascontiguousarray(tile, dtype=np.uint8))
    size = max(9, round(26 * max(0.35, tile.shape[1] / 700.0)))  # the height OpenCV's labels had
    font = ImageFont.load_default(size=size)
    draw = ImageDraw.Draw(picture)
    _, _, right, bottom = draw.textbbox((3, 3), text, font=font)
    draw.rectangle((0, 0, right + 3, bottom + 3), fill=(0, 0, 0))
    draw.text((3, 3), text, fill=(255, 255, 255), font=font)
    return np.asarray(picture).copy()


def grid(
    rows: Sequence[Sequence[tuple[str, np.ndarray] | None]], tile_width: int = 400, gap: int = 4
) -> np.ndarray:
    """An overview picture: rows of labelled RGB uint8 tiles (``None`` leaves a cell empty), on white."""
    cells = [[None if c is None else label(shrink(c[1], tile_width), c[0]) for c in row] for row in rows]
    filled = [c for row in cells for c in row if c is not None]
    if not filled:
        raise ValueError("grid needs at least one tile")
    th = max(c.shape[0] for c in filled)
    tw = max(c.shape[1] for c in filled)
    ncols = max(len(row) for row in cells)
    out = np.full((len(cells) * (th + gap) - gap, ncols * (tw + gap) - gap, 3), 255, np.uint8)
    for i, row in enumerate(cells):
        for j, c in enumerate(row):
            if c is not None:
                y, x = i * (th + gap), j * (tw + gap)
                out[y : y + c.shape[0], x : x + c.shape[1]] = c
    return out
