"""Filling invalid (NaN) disparities before filtering, so that NaN never spreads to valid pixels."""

from __future__ import annotations

import math
import weakref

import torch

from mestereo.fusion.masks import all_true, finite
from mestereo.fusion.measures import grey
from mestereo.fusion.pyramid import pyr_down, pyr_up
from mestereo.numerics import exp_floored


def push_pull_fill(x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Fill the pixels where ``valid`` is false from their valid surroundings (push–pull interpolation).

    Valid pixels keep their values; each invalid one takes the normalised Gaussian-pyramid average of
    the valid pixels around it, from the finest level that has any. An image with no valid pixel
    becomes 0.

    Args:
        x: ``(B, C, H, W)``; its values at invalid pixels are ignored (they may be NaN).
        valid: bool ``(B, C, H, W)``.

    Example:
        >>> x = torch.tensor([[1.0, float("nan"), 3.0]]).expand(3, 3).reshape(1, 1, 3, 3)
        >>> push_pull_fill(x, x.isfinite())[0, 0, 1, 1].item()
        2.0
    """
    v = valid.to(x.dtype)
    num = [torch.where(valid, x, torch.zeros_like(x))]
    den = [v]
    while max(num[-1].shape[-2:]) > 1:  # down to 1 x 1, so that a thin image fills too
        both = pyr_down(torch.cat([num[-1], den[-1]], dim=1))
        c = x.shape[1]
        num.append(both[:, :c])
        den.append(both[:, c:])
    estimate = None
    for n, d in zip(reversed(num), reversed(den)):
        has = d > 1e-8
        own = n / torch.where(has, d, torch.ones_like(d))
        if estimate is None:
            estimate = torch.where(has, own, torch.zeros_like(own))
        else:
            estimate = torch.where(has, own, pyr_up(estimate, tuple(n.shape[-2:])))
    return torch.where(valid, x, estimate)


def fill_across_exposures(
    disparities: torch.Tensor, valid: torch.Tensor, weights: torch.Tensor | None = None
) -> torch.Tensor:
    """Give each invalid disparity the weighted mean of the exposures valid at that pixel.

    Pixels where no exposure is valid are filled spatially with :func:`push_pull_fill`.

    Args:
        disparities: ``(B, N, 1, H, W)`` (NaN where invalid).
        valid: bool ``(B, N, 1, H, W)``.
        weights: ``(B, N, 1, H, W)``, used where valid; ``None``: equal weights (the plain mean, in fewer passes).
    """
    d = torch.where(valid, disparities, torch.zeros_like(disparities))
    count = valid.sum(1, keepdim=True).to(d.dtype)
    any_valid = count > 0
    # the plain mean also where the weights of the valid exposures are all zero
    plain = d.sum(1, keepdim=True) / count.clamp_min(1)
    if weights is None:
        mean = plain
    else:
        w = torch.where(valid, weights, torch.zeros_like(weights))
        total = w.sum(1, keepdim=True)
        mean = (w * d).sum(1, keepdim=True) / torch.where(total > 0, total, torch.ones_like(total))
        mean = torch.where(total > 0, mean, plain)
    if torch.compiler.is_compiling() or any_valid.is_meta or not bool(any_valid.all()):
        mean = push_pull_fill(mean[:, 0], any_valid[:, 0]).unsqueeze(1)
    return torch.where(valid, disparities, mean.expand_as(disparities))


def _pull(estimate: torch.Tensor, est_guide: torch.Tensor, fine_guide: torch.Tensor, at: tuple[torch.Tensor, ...],
          inv: float) -> torch.Tensor:
    """The joint-bilateral pull of :func:`guided_fill` at the fine pixels ``at`` (batch, row and column indices):
    the coarse ``estimate`` ``(B, C, h, w)`` of the 3 x 3 coarse neighbours of each, weighted by the distance
    of the coarse guide ``est_guide`` from the pixel's own ``fine_guide`` ``(B, G, H, W)``; ``(n, C)``.

    The neighbours of fine pixel ``(i, j)`` are the coarse pixels under ``(i + dy, j + dx)``, ``dy, dx`` in
    ``{-2, 0, 2}``, the edge repeated; only the pixels that need a value are computed (a fused map has few).
    """
    b, i, j = at
    h, w = fine_guide.shape[-2:]
    own_guide = fine_guide[b, :, i, j]
    total = weight = None
    for dy in (-2, 0, 2):
        rows = (i + dy).clamp(0, h - 1) // 2
        for dx in (-2, 0, 2):
            cols = (j + dx).clamp(0, w - 1) // 2
            spatial = math.exp(-0.5 * (dy * dy + dx * dx) / 4.0)
            distance = (own_guide - est_guide[b, :, rows, cols]).square().sum(1, keepdim=True)
            wt = spatial * (exp_floored(-distance * inv) + 1e-6)
            value = wt * estimate[b, :, rows, cols]
            total = value if total is None else total + value
            weight = wt if weight is None else weight + wt
    return total / weight


def guided_fill(x: torch.Tensor, valid: torch.Tensor, guide: torch.Tensor, sigma: float = 0.1) -> torch.Tensor:
    """Fill the pixels where ``valid`` is false from their valid surroundings, stopping at edges of ``guide``.

    An edge-aware push–pull: the push builds the Gaussian pyramid of the valid values (as
    :func:`push_pull_fill`) and beside it the average ``guide`` colour of the pixels each coarse value
    comes from; the pull brings every missing pixel the coarse values of its 3 x 3 coarse neighbours,
    each weighted by ``exp(-|guide(p) - guide_coarse(q)|^2 / (2 sigma^2))`` (joint bilateral upsampling),
    so a hole takes its value from the side of an image edge it belongs to. Valid pixels keep their values;
    an image with no valid pixel becomes 0. ``sigma -> inf`` gives a plain (unguided) push–pull.

    Args:
        x: ``(B, C, H, W)``; its values at invalid pixels are ignored (they may be NaN).
        valid: bool ``(B, C, H, W)`` or ``(B, 1, H, W)``.
        guide: ``(B, G, H, W)``, e.g. the left grey image in [0, 1].
        sigma: colour tolerance of the guide, > 0.

    Example:
        >>> g = torch.tensor([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]).expand(6, 6).reshape(1, 1, 6, 6)
        >>> x = torch.tensor([2.0, 2.0, float("nan"), float("nan"), 9.0, 9.0]).expand(6, 6).reshape(1, 1, 6, 6)
        >>> guided_fill(x, x.isfinite(), g, sigma=0.05)[0, 0, 3, 2:4].round()
        tensor([2., 9.])
    """
    if guide.ndim != 4 or guide.shape[0] != x.shape[0] or guide.shape[-2:] != x.shape[-2:]:
        raise ValueError(f"guide must have shape (B, G, H, W) with B, H, W of x {tuple(x.shape)}, "
                         f"got {tuple(guide.shape)}")
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma!r}")
    valid = valid.expand_as(x)
    g = guide.to(x.dtype)
    c = x.shape[1]
    v = valid.to(x.dtype)
    # the guide is averaged over the valid pixels only: a coarse value's colour is that of its sources
    v_any = v.amax(1, keepdim=True)
    num, den, gnum, gden, guides = [torch.where(valid, x, torch.zeros_like(x))], [v], [g * v_any], [v_any], [g]
    while max(num[-1].shape[-2:]) > 1:  # down to 1 x 1, so that a thin image fills too
        both = pyr_down(torch.cat([num[-1], den[-1], gnum[-1], gden[-1], guides[-1]], dim=1))
        k = g.shape[1]
        num.append(both[:, :c])
        den.append(both[:, c : 2 * c])
        gnum.append(both[:, 2 * c : 2 * c + k])
        gden.append(both[:, 2 * c + k : 2 * c + k + 1])
        guides.append(both[:, 2 * c + k + 1 :])
    inv = 1.0 / (2.0 * sigma * sigma)
    estimate, est_guide = None, None
    for level in reversed(range(len(num))):
        n, d = num[level], den[level]
        has = d > 1e-8
        own = n / torch.where(has, d, torch.ones_like(d))
        gd = gden[level]
        own_guide = gnum[level] / torch.where(gd > 1e-8, gd, torch.ones_like(gd))
        if estimate is None:
            estimate = torch.where(has, own, torch.zeros_like(own))
            est_guide = torch.where(gd > 1e-8, own_guide, guides[level])
            continue
        # the pixels without a value of their own at this level take the pull from the coarser level
        missing = ~has.all(1)
        fine_guide = guides[level]
        filled = torch.where(has, own, torch.zeros_like(own))
        if bool(missing.any()):
            at = missing.nonzero(as_tuple=True)
            rows = filled.permute(0, 2, 3, 1)  # (B, h, w, C): one row of channels per pixel
            pulled = _pull(estimate, est_guide, fine_guide, at, inv)
            keep = has.permute(0, 2, 3, 1)[at]
            filled = rows.index_put(at, torch.where(keep, rows[at], pulled)).permute(0, 3, 1, 2)
        estimate = filled
        est_guide = torch.where(gd > 1e-8, own_guide, fine_guide)
    return torch.where(valid, x, estimate)


# Eager inside a compiled fusion: the pyramid of shrinking sizes stops Inductor (PyTorch 2.13) on an assertion
# of its symbolic shapes, so the compiled graph breaks here and the fill runs as written.
@torch.compiler.disable
def fill_holes(
    fused: torch.Tensor, known: torch.Tensor, images: torch.Tensor | None = None, sigma: float = 0.1
) -> torch.Tensor:
    """Fill a fused disparity ``(B, 1, H, W)`` where not ``known``, edge-aware from the left images.

    With ``images`` ``(B, N, 3, H, W)`` (the exposures' left images) the guide of :func:`guided_fill` is their
    mean grey level (an edge seen in any exposure stops the fill); without, a plain :func:`push_pull_fill`.

    Example:
        >>> d = torch.full((1, 1, 4, 4), 3.0)
        >>> d[..., 1, 1] = float("nan")
        >>> round(fill_holes(d, d.isfinite(), torch.rand(1, 2, 3, 4, 4))[0, 0, 1, 1].item(), 4)
        3.0
    """
    if fused.is_meta or all_true(known):
        return fused  # nothing to fill (or no values to look at)
    if images is None:
        return push_pull_fill(fused, known)
    guide = grey(images.to(fused.dtype)).mean(1)
    return guided_fill(fused, known, guide, sigma)


def fused_confidence(
    disparities: torch.Tensor, weights: torch.Tensor, fused: torch.Tensor, tolerance: float = 1.0
) -> torch.Tensor:
    """The fusion's own estimate that each fused pixel is right: ``(B, N, 1, H, W)`` x2, ``(B, 1, H, W)`` ->
    ``(B, 1, H, W)`` in [0, 1].

    The weight that the exposures valid at a pixel put on a disparity that agrees with the fused one,
    ``sum_k w_k exp(-(d_k - fused)^2 / (2 tolerance^2))`` over valid ``k``: 1 where the weights pick
    exposures that agree with the result, lower where they are spread over exposures that disagree, and 0
    where no exposure matched (a filled pixel, or a hole).

    Example:
        >>> d = torch.tensor([4.0, 4.0, float("nan")]).view(1, 3, 1, 1, 1)
        >>> w = torch.tensor([0.5, 0.5, 0.0]).view(1, 3, 1, 1, 1)
        >>> fused_confidence(d, w, torch.full((1, 1, 1, 1), 4.0)).item()
        1.0
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance must be positive, got {tolerance!r}")
    valid = finite(disparities) & finite(fused)[:, None]
    err = torch.where(valid, disparities - fused[:, None], torch.zeros_like(disparities))
    agree = exp_floored(-0.5 * (err / tolerance).square())
    w = torch.where(valid, weights.to(disparities.dtype), torch.zeros_like(disparities))
    return (w * agree).sum(1).clamp(0, 1)


class FillGuide:
    """The left images of a fusion's last ``weights()`` call, for the edge-aware fill of the blend of exactly those
    weights: ``blend(disparities, weights)`` is called without images, and the fill finds them here.

    It holds a weak reference to the weights, so another tensor (or none) gets no guide, and it does not keep the
    weights alive. A copy (pickle, ``copy.deepcopy``) starts empty: the guide belongs to one call.

    Example:
        >>> guide, w, images = FillGuide(), torch.ones(1, 2, 1, 4, 4), torch.rand(1, 2, 3, 4, 4)
        >>> guide.remember(w, images)
        >>> guide.images_for(w, None) is not None, guide.images_for(w.clone(), None)
        (True, None)
    """

    def __init__(self) -> None:
        self._last: tuple[weakref.ref, torch.Tensor] | None = None

    def remember(self, weights: torch.Tensor, images: torch.Tensor) -> None:
        """Keep ``images`` for these ``weights`` (not while a graph is traced: the graph holds no Python state)."""
        if not torch.compiler.is_compiling():
            self._last = (weakref.ref(weights), images.detach())

    def images_for(self, weights: torch.Tensor | None, images: torch.Tensor | None) -> torch.Tensor | None:
        """``images`` when given, else those remembered with ``weights`` (``None`` for any other tensor)."""
        if images is None and self._last is not None and weights is not None and self._last[0]() is weights:
            return self._last[1]
        return images

    def __getstate__(self) -> dict:
        return {"_last": None}  # a weak reference does not pickle
