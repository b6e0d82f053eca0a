"""Sparse hints from a classical matcher for a learned one (Guided Stereo Matching, Poggi et al. 2019)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mestereo._checks import check_float, check_shape, check_tensor
from mestereo.numerics import exp_floored


def pool_hints(hints: torch.Tensor, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Full-resolution hints ``(B, 1, H, W)`` (pixels, NaN = none) -> their mean over each ``factor x factor``
    cell, in the cell's pixels, and the share of the cell that had a hint: two ``(B, 1, H/f, W/f)`` maps.

    Example:
        >>> h = torch.tensor([[[[8.0, float("nan")], [8.0, 4.0]]]])
        >>> [t.flatten().tolist() for t in pool_hints(h, 2)]
        [[3.3333332538604736], [0.75]]
    """
    check_tensor(hints, "hints")
    check_shape(hints, "hints", "B,1,H,W")
    check_float(hints, "hints")
    valid = torch.isfinite(hints).to(hints.dtype)
    total = F.avg_pool2d(hints.nan_to_num(0.0) * valid, factor)
    share = F.avg_pool2d(valid, factor)
    return total / share.clamp(min=1e-6) / factor, share


def hint_peaks(candidates: int, hints: torch.Tensor, valid: torch.Tensor, width: float = 1.0) -> torch.Tensor:
    """``valid * exp(-(d - hint)**2 / (2 width**2))`` for every candidate ``d``: ``(B, candidates, h, w)``.

    Added (with a learned gain) to a cost volume's scores, it is the logarithm of Guided Stereo
    Matching's multiplicative Gaussian modulation: where a hint is valid the candidates near it win.

    Example:
        >>> hint_peaks(3, torch.ones(1, 1, 1, 1), torch.ones(1, 1, 1, 1)).flatten()
        tensor([0.6065, 1.0000, 0.6065])
    """
    d = torch.arange(candidates, device=hints.device, dtype=hints.dtype).view(1, -1, 1, 1)
    return valid * exp_floored(-((d - hints.nan_to_num(0.0)) ** 2) / (2 * width**2))


def drop_hints(hints: torch.Tensor, keep: tuple[float, float], none: float, generator=None) -> torch.Tensor:
    """Training-time dropout of hints ``(B, 1, H, W)``: per pair a share in ``keep`` is kept at random, and
    with probability ``none`` the pair gets no hint at all, so the network learns to use hints, not copy them."""
    b = hints.shape[0]
    options = {"device": hints.device, "dtype": hints.dtype, "generator": generator}
    share = torch.rand(b, 1, 1, 1, **options) * (keep[1] - keep[0]) + keep[0]
    share = share * (torch.rand(b, 1, 1, 1, **options) >= none)
    kept = torch.rand(hints.shape, **options) < share
    return torch.where(kept, hints, torch.full_like(hints, float("nan")))


def trust_hints(disparity: torch.Tensor, hints: torch.Tensor, tolerance: float) -> torch.Tensor:
    """Where a hint is valid and ``disparity`` departs from it by more than ``tolerance`` px, take the hint.

    The network refines the hints it agrees with and keeps its own value where there is none; where the two
    disagree by more than ``tolerance`` the left-right-checked classical match wins. The hints reach the
    network pooled to 1/4 of the resolution, which blends both sides of a depth edge; this keeps their full
    resolution. ``(B, 1, H, W)`` both, a hint that is not finite = no hint (a NaN of the network stays NaN);
    returns ``(B, 1, H, W)`` in the wider of the two dtypes.

    Example:
        >>> d = torch.tensor([[[[10.0, 10.0, 10.0]]]])
        >>> trust_hints(d, torch.tensor([[[[11.0, 20.0, float("nan")]]]]), 3.0).flatten().tolist()
        [10.0, 20.0, 10.0]
    """
    check_tensor(disparity, "disparity")
    check_tensor(hints, "hints")
    check_shape(disparity, "disparity", "B,1,H,W")
    if hints.shape != disparity.shape:
        raise ValueError(f"hints {tuple(hints.shape)} must have the shape of disparity {tuple(disparity.shape)}")
    check_float(disparity, "disparity")
    check_float(hints, "hints")
    check_tolerance(tolerance, "tolerance")
    # the wider of the two dtypes: a bfloat16 output (autocast) must not round the hints it takes
    dtype = torch.promote_types(disparity.dtype, hints.dtype)
    disparity, hints = disparity.to(dtype), hints.to(dtype)
    return torch.where(hints.isfinite() & ((disparity - hints).abs() > tolerance), hints, disparity)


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
    background = torch.fmin(_nearest_on_row(hints, count), _nearest_on_row(hints.flip(-1), count).flip(-1))
    hole = ~hints.isfinite()
    background = torch.where(hole, background, hints)
    if window == 1:
        return background
    windows = F.pad(background, (0, 0, window // 2, window // 2), mode="replicate").unfold(2, window, 1)
    return background.masked_scatter(hole, windows[hole].nanmedian(-1).values)


def _nearest_on_row(hints: torch.Tensor, count: int = 1) -> torch.Tensor:
    """The median of the ``count`` nearest valid hints at or left of every pixel (of those there are; NaN where
    there is none)."""
    valid = hints.isfinite()
    columns = torch.arange(hints.shape[-1], device=hints.device).expand_as(hints)
    last = torch.where(valid, columns, torch.full_like(columns, -1)).cummax(-1).values
    values = hints.nan_to_num(0.0, 0.0, 0.0)
    found = []
    for k in range(count):
        if k == 1:  # the hint before each column's nearest one: the nearest at or left of the column before it
            before = torch.cat([torch.full_like(last[..., :1], -1), last[..., :-1]], dim=-1)
        if k > 0:
            last = torch.where(last >= 0, torch.gather(before, -1, last.clamp(min=0)), last)
        value = torch.gather(values, -1, last.clamp(min=0))
        found.append(torch.where(last >= 0, value, torch.full_like(value, float("nan"))))
    return found[0] if count == 1 else _lower_median(found)


def _lower_median(values: list[torch.Tensor]) -> torch.Tensor:
    """The lower median of the finite ones of a few equally shaped tensors, pixel by pixel (NaN where none is):
    an odd-even transposition sort of the list (NaN sorted last as infinity), as ``nanmedian`` over a stacked
    dimension would give, without its cost on a dimension of a few elements."""
    count = torch.stack([v.isfinite() for v in values]).sum(0)
    order = [v.nan_to_num(float("inf")) for v in values]
    for step in range(len(order)):
        for i in range(step % 2, len(order) - 1, 2):
            order[i], order[i + 1] = torch.minimum(order[i], order[i + 1]), torch.maximum(order[i], order[i + 1])
    median = torch.gather(torch.stack(order), 0, ((count - 1).clamp(min=0) // 2)[None])[0]
    return torch.where(count > 0, median, torch.full_like(median, float("nan")))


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


def check_tolerance(value: object, name: str) -> float:
    """``value`` as a tolerance in pixels: a real number ``>= 0`` (``TypeError`` / ``ValueError`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name} must be a number of pixels, got {type(value).__name__} {value!r}")
    if not value >= 0:
        raise ValueError(f"{name} must be a number of pixels >= 0, got {value!r}")
    return float(value)
