"""The classical fill of a left-right-checked matcher's holes: the background of each hole's row.

Where a left-right check rejects a match, the pixel is most often occluded (background that only one camera
sees). :func:`fill_hint_holes` bounds or replaces a disparity there by the farther side of its row; SGBM uses it
on its own map (``SGBMStereo(holes="background")``), the guided network on its output, with SGBM's map as the
hints.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mestereo._checks import check_float, check_shape, check_tensor
from mestereo.numerics import lower_median

HOLE_RULES = ("cap", "background")


def row_background(hints: torch.Tensor, window: int = 1, count: int = 1) -> torch.Tensor:
    """The background of every hole of ``hints``: the farther (smaller) of its left and right sides on its row, each
    side the lower median of the ``count`` nearest valid hints there, then the median of that over ``window`` rows.

    Where a left-right-checked matcher leaves a hole, the pixel is most often occluded: background that only
    one camera sees, beside a nearer surface. The background of its row is then the best guess classical
    stereo has (Hirschmueller's fill of occlusions). A single row's guess follows one stray hint; the median
    over ``window`` rows centred on the hole (odd, NaN-aware, the edge rows repeated) keeps the rows
    consistent, and is exact on a surface slanted from top to bottom. ``(B, 1, H, W)`` -> ``(B, 1, H, W)``; a
    hint that is not finite = none; a valid hint is its own background; NaN where no row of the window has a
    hint. The median is taken at the holes only (it costs ``window`` values per hole).

    Example:
        >>> h = torch.tensor([[[[30.0, float("nan"), float("nan"), 10.0, float("nan")]]]])
        >>> row_background(h).flatten().tolist()
        [30.0, 10.0, 10.0, 10.0, 10.0]
    """
    check_tensor(hints, "hints")
    check_shape(hints, "hints", "B,1,H,W")
    check_float(hints, "hints")
    window = check_window(window, "window")
    count = check_count(count, "count")
    hole = ~hints.isfinite()
    # a valid hint is its own background: the nearest hints are looked up at the holes only
    rows, columns = hole.flatten(0, 2).nonzero(as_tuple=True)
    flat = hints.flatten(0, 2)
    left = _nearest_on_row(flat, rows, columns, count)
    right = _nearest_on_row(flat.flip(-1), rows, flat.shape[-1] - 1 - columns, count)
    background = hints.masked_scatter(hole, torch.fmin(left, right))
    if window == 1:
        return background
    windows = F.pad(background, (0, 0, window // 2, window // 2), mode="replicate").unfold(2, window, 1)
    return background.masked_scatter(hole, windows[hole].nanmedian(-1).values)


def _nearest_on_row(rows_of_hints: torch.Tensor, rows: torch.Tensor, columns: torch.Tensor,
                    count: int = 1) -> torch.Tensor:
    """At the pixels ``(rows, columns)`` of ``(R, W)`` hints, the median of the ``count`` nearest valid hints at or
    left of each (of those there are; NaN where there is none): a 1-D tensor in the order of the pixels given."""
    valid = rows_of_hints.isfinite()
    # int32: cummax on int64 takes three times as long on a CPU
    positions = torch.arange(rows_of_hints.shape[-1], device=rows_of_hints.device, dtype=torch.int32)
    last = torch.where(valid, positions, -1).cummax(-1).values
    found = []
    column = last[rows, columns].long()
    for k in range(count):
        if k > 0:  # the hint before the one found: the nearest at or left of the column before it
            column = torch.where(column >= 1, last[rows, (column - 1).clamp(min=0)].long(), -1)
        value = rows_of_hints[rows, column.clamp(min=0)]
        found.append(torch.where(column >= 0, value, torch.full_like(value, float("nan"))))
    return found[0] if count == 1 else lower_median(found)


def fill_hint_holes(disparity: torch.Tensor, hints: torch.Tensor, rule: str = "cap", window: int = 1,
                    count: int = 1) -> torch.Tensor:
    """Where there is no hint, bound or replace ``disparity`` by the background of its row (:func:`row_background`:
    each side the lower median of ``count`` hints, the median over ``window`` rows).

    A learned matcher spreads the foreground into occlusions (the blob next to a depth edge); the matcher's
    holes mark them. ``rule="cap"``: the output there is never nearer than the row's background
    (``min(disparity, background)``), so the network keeps every value that is farther; ``"background"``:
    the background itself. Pixels with a hint, and holes whose window of rows has none, keep ``disparity``.
    ``(B, 1, H, W)`` both; returns ``(B, 1, H, W)`` in the wider of the two dtypes.

    Example:
        >>> d = torch.tensor([[[[30.0, 25.0, 5.0, 10.0]]]])
        >>> h = torch.tensor([[[[30.0, float("nan"), float("nan"), 10.0]]]])
        >>> fill_hint_holes(d, h).flatten().tolist()
        [30.0, 10.0, 5.0, 10.0]
        >>> fill_hint_holes(d, h, "background").flatten().tolist()
        [30.0, 10.0, 10.0, 10.0]
    """
    check_tensor(disparity, "disparity")
    check_shape(disparity, "disparity", "B,1,H,W")
    check_float(disparity, "disparity")
    if hints.shape != disparity.shape:
        raise ValueError(f"hints {tuple(hints.shape)} must have the shape of disparity {tuple(disparity.shape)}")
    rule = check_hole_rule(rule, "rule")
    background = row_background(hints, window, count)
    dtype = torch.promote_types(disparity.dtype, hints.dtype)
    disparity, background = disparity.to(dtype), background.to(dtype)
    bound = torch.minimum(disparity, background) if rule == "cap" else background
    return torch.where(hints.isfinite() | background.isnan(), disparity, bound)


def check_hole_rule(value: object, name: str) -> str:
    """``value`` as one of :data:`HOLE_RULES` (``TypeError`` / ``ValueError`` otherwise)."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {HOLE_RULES}, got {type(value).__name__} {value!r}")
    if value not in HOLE_RULES:
        raise ValueError(f"{name} must be one of {HOLE_RULES}, got {value!r}")
    return value


def check_count(value: object, name: str) -> int:
    """``value`` as a number of hints: an ``int >= 1`` (``TypeError`` / ``ValueError`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be a number of hints, got {type(value).__name__} {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be a number of hints >= 1, got {value!r}")
    return value


def check_window(value: object, name: str) -> int:
    """``value`` as a window of rows: an odd ``int >= 1`` (``TypeError`` / ``ValueError`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an odd number of rows, got {type(value).__name__} {value!r}")
    if value < 1 or value % 2 == 0:
        raise ValueError(f"{name} must be an odd number of rows >= 1, got {value!r}")
    return value
