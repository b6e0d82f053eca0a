"""Pictures at the end of a run: the learning curve (from the metrics CSV) and validation predictions.

Drawn with Pillow (a dependency of scikit-image), so no plotting library is needed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from mestereo.evaluation import visualize as vis
from mestereo.image import write_png


def read_metrics(path: str | Path) -> dict[str, list[float]]:
    """The per-step metrics CSV as columns of floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: [float(r[k]) if r[k] not in ("", None) else math.nan for r in rows] for k in rows[0]}


def smooth(values: Sequence[float], window: int) -> np.ndarray:
    """Running mean over the last ``window`` values (shorter at the start)."""
    v = np.asarray(values, dtype=np.float64)
    c = np.cumsum(np.insert(v, 0, 0.0))
    idx = np.arange(1, len(v) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def learning_curve(metrics_csv: str | Path, out: str | Path, keys: Sequence[str] = ("loss", "epe"),
                   size: tuple[int, int] = (720, 420)) -> Path:
    """A PNG of ``keys`` against the step (log scale, raw in light colours, smoothed in strong ones)."""
    columns = read_metrics(metrics_csv)
    steps = np.asarray(columns.get("step", []), dtype=np.float64)
    width, height = size
    margin = (60, 20, 20, 40)  # left, top, right, bottom
    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)
    plot = (margin[0], margin[1], width - margin[2], height - margin[3])
    draw.rectangle(plot, outline=(0, 0, 0))
    series = {k: np.asarray(columns[k]) for k in keys if k in columns}
    finite = [v[np.isfinite(v) & (v > 0)] for v in series.values()]
    finite = [v for v in finite if v.size]
    if len(steps) and finite:
        lo = math.log10(min(v.min() for v in finite))
        hi = math.log10(max(v.max() for v in finite))
        hi = hi if hi > lo else lo + 1
        x0, x1 = steps.min(), max(steps.max(), steps.min() + 1)

        def xy(s: float, v: float) -> tuple[float, float]:
            x = plot[0] + (s - x0) / (x1 - x0) * (plot[2] - plot[0])
            y = plot[3] - (math.log10(v) - lo) / (hi - lo) * (plot[3] - plot[1])
            return x, y

        colours = [((31, 119, 180), (174, 199, 232)), ((214, 39, 40), (255, 152, 150)),
                   ((44, 160, 44), (152, 223, 138))]
        window = max(1, len(steps) // 30)
        for (name, values), (strong, light) in zip(series.items(), colours):
            for line, colour in ((values, light), (smooth(values, window), strong)):
                points = [xy(s, v) for s, v in zip(steps, line) if np.isfinite(v) and v > 0]
                if len(points) > 1:
                    draw.line(points, fill=colour, width=2 if colour is strong else 1)
            draw.text((plot[2] - 150, plot[1] + 8 + 14 * list(series).index(name)), name, fill=strong)
        for k in range(math.floor(lo), math.ceil(hi) + 1):
            if lo <= k <= hi:
                y = xy(x0, 10.0**k)[1]
                draw.line((plot[0] - 4, y, plot[0], y), fill=(0, 0, 0))
                draw.text((4, y - 6), f"1e{k}", fill=(0, 0, 0))
        draw.text((plot[0], plot[3] + 6), f"step {int(x0)}", fill=(0, 0, 0))
        draw.text((plot[2] - 70, plot[3] + 6), f"step {int(steps.max())}", fill=(0, 0, 0))
    return write_png(out, np.asarray(image))


def prediction_grid(rows: Sequence[Sequence[tuple[str, np.ndarray]]], out: str | Path) -> Path:
    """A PNG grid of labelled RGB uint8 tiles (the apps' overview layout)."""
    return write_png(out, vis.grid(rows, tile_width=320))
