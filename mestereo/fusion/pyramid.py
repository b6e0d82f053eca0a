"""Burt–Adelson pyramids that reproduce OpenCV's ``pyrDown`` / ``pyrUp`` exactly, and the pyramid blend.

Kornia's ``pyrdown`` resamples bilinearly to ``floor(H/2)``; OpenCV (and the Mertens fusion the
paper follows) blurs with the 5-tap binomial kernel [1 4 6 4 1]/16 and keeps every second pixel,
giving ``ceil(H/2)``. The filters here are written as shifted slices of one padded tensor: they are
exact, differentiable, and much cheaper on a CPU than a grouped 5x5 convolution.
"""

from __future__ import annotations

import functools

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_float, check_shape, check_tensor


def _check_image(x: torch.Tensor, name: str = "input") -> None:
    check_tensor(x, name)
    check_shape(x, name, "B,C,H,W")
    check_float(x, name)


def max_levels(height: int, width: int) -> int:
    """Default pyramid depth: ``floor(log2(min(H, W)))`` reductions, i.e. that many + 1 levels.

    This is OpenCV's Mertens ``maxlevel`` (computed with float32 logs, as OpenCV does), so a
    500 x 741 image gets 9 levels, the last one 2 x 3 pixels.
    """
    m = min(height, width)
    if m < 1:
        raise ValueError(f"image size must be at least 1 x 1, got {height} x {width}")
    return _float32_log2(m) + 1


@torch.compiler.disable
@functools.lru_cache(maxsize=4096)
def _float32_log2(m: int) -> int:
    # a Python number, computed eagerly and cached: a traced graph reads it without a tensor-to-int step
    ratio = torch.log(torch.tensor(float(m), dtype=torch.float32)) / torch.log(torch.tensor(2.0, dtype=torch.float32))
    return int(ratio.item())


def _taps5_into(out: torch.Tensor, a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, d: torch.Tensor,
                e: torch.Tensor) -> None:
    """Binomial 5-tap sum ``a + 4 b + 6 c + 4 d + e`` of five equally shaped views, written into ``out``."""
    if torch.is_grad_enabled() and a.requires_grad:
        out.copy_(torch.add(a, e))  # autograd takes no out= argument; an in-place copy it does
    else:
        torch.add(a, e, out=out)
    out.add_(torch.add(b, d), alpha=4.0)
    out.add_(c, alpha=6.0)


def _reflect101(i: int, n: int) -> int:
    """Index ``i`` of a side of length ``n`` folded into it as ``BORDER_REFLECT_101`` does (repeatedly)."""
    if n == 1:
        return 0
    i %= 2 * (n - 1)
    return 2 * (n - 1) - i if i >= n else i


def _down_taps(x: torch.Tensor, dim: int) -> torch.Tensor:
    """The binomial taps of :func:`pyr_down` along ``dim`` (-2 or -1) at the even positions: ``(n + 1) // 2``.

    Output ``i`` sums inputs ``2i - 2 .. 2i + 2``. Where all five lie inside, they are strided views of ``x`` (no
    padded copy: the pad was a whole memory pass); the one or two outputs at each end read reflected indices.
    """
    n = x.shape[dim]
    n_out = (n + 1) // 2
    shape = list(x.shape)
    shape[dim] = n_out
    out = x.new_empty(shape)
    inner = max(0, (n - 3) // 2)  # outputs 1 .. inner need no border

    def along(index: slice | int) -> tuple:
        return (Ellipsis, index) if dim == -1 else (Ellipsis, index, slice(None))

    if inner >= 1:
        _taps5_into(out[along(slice(1, inner + 1))], *(x[along(slice(k, k + 2 * inner - 1, 2))] for k in range(5)))
    for i in [0, *range(inner + 1, n_out)]:
        _taps5_into(out[along(i)], *(x[along(_reflect101(2 * i - 2 + k, n))] for k in range(5)))
    return out


def pyr_down(x: torch.Tensor) -> torch.Tensor:
    """Blur with the 5x5 binomial kernel and drop odd rows and columns, exactly as ``cv2.pyrDown``.

    Borders reflect without repeating the edge (OpenCV's ``BORDER_REFLECT_101``).

    Args:
        x: image ``(B, C, H, W)``, floating point.

    Returns:
        ``(B, C, (H + 1) // 2, (W + 1) // 2)``.

    Example:
        >>> pyr_down(torch.rand(1, 3, 5, 8)).shape
        torch.Size([1, 3, 3, 4])
    """
    _check_image(x)
    # vertical taps on the even output rows only, then horizontal taps on the even columns
    return _down_taps(_down_taps(x, -2), -1).mul_(1.0 / 256.0)


def _pad_reflect101(x: torch.Tensor, pad: int) -> torch.Tensor:
    """Reflect-101 padding that also works on images narrower than the pad (OpenCV folds repeatedly)."""
    h, w = x.shape[-2:]
    if h > pad and w > pad:
        return F.pad(x, (pad, pad, pad, pad), mode="reflect")
    return x[..., _reflect101_index(h, pad, x.device)[:, None], _reflect101_index(w, pad, x.device)[None, :]]


def _reflect101_index(n: int, pad: int, device: torch.device) -> torch.Tensor:
    i = torch.arange(-pad, n + pad, device=device)
    if n == 1:
        return torch.zeros_like(i)
    period = 2 * (n - 1)
    i = torch.remainder(i, period)
    return torch.where(i >= n, period - i, i)


def _up_pairs_into(
    out: torch.Tensor, prev: torch.Tensor, cur: torch.Tensor, nxt: torch.Tensor, dim: int, scale: float = 1.0
) -> None:
    """Write ``even = prev + 6 cur + next`` and ``odd = 4 (cur + next)``, times ``scale``, interleaved along ``dim``.

    Slice assignments into one buffer: an interleaving ``stack`` or a padding ``cat`` along the last
    dimension costs more than the arithmetic on a CPU.
    """
    even = torch.add(prev, nxt).add_(cur, alpha=6.0)
    if scale != 1.0:
        even.mul_(scale)
    odd = torch.add(cur, nxt).mul_(4.0 * scale)
    index_even = [slice(None)] * out.ndim
    index_odd = [slice(None)] * out.ndim
    index_even[dim], index_odd[dim] = slice(0, None, 2), slice(1, None, 2)
    out[tuple(index_even)] = even
    out[tuple(index_odd)] = odd


def pyr_up(x: torch.Tensor, size: tuple[int, int] | None = None) -> torch.Tensor:
    """Upsample by two with the binomial kernel, exactly as ``cv2.pyrUp(x, dstsize=size)``.

    Zero insertion followed by the 5x5 kernel (times 4) is computed polyphase: along each axis,
    even outputs are ``x[i-1] + 6 x[i] + x[i+1]`` and odd ones ``4 (x[i] + x[i+1])``, over 64 in
    all. As in OpenCV, the top/left edge reflects (``x[-1] = x[1]``) and the bottom/right edge
    repeats (``x[S] = x[S-1]``).

    Args:
        x: image ``(B, C, H, W)``, floating point.
        size: output ``(height, width)``, each ``2 S`` or ``2 S - 1`` for an input side ``S``
            (the ``2 S - 1`` result is the ``2 S`` one cropped). Defaults to ``(2 H, 2 W)``.

    Returns:
        ``(B, C, size[0], size[1])``.

    Example:
        >>> pyr_up(torch.rand(1, 1, 3, 4), (5, 8)).shape
        torch.Size([1, 1, 5, 8])
    """
    _check_image(x)
    h, w = x.shape[-2:]
    oh, ow = size if size is not None else (2 * h, 2 * w)
    if oh not in (2 * h, 2 * h - 1) or ow not in (2 * w, 2 * w - 1):
        raise ValueError(f"pyr_up size must be (2H or 2H-1, 2W or 2W-1) for input {h} x {w}, got {(oh, ow)}")
    lead = x.shape[:-2]
    # horizontal pass first: its interleaving writes (strided along the last dimension, the slow kind) then
    # cover half the output, and the vertical pass writes whole rows. The 1/64 (a power of two: exact) is
    # applied on the small image. The buffer has a spare row at each side for the vertical border.
    p = torch.cat([x[..., 1:2] if w > 1 else x[..., :1], x, x[..., -1:]], dim=-1)
    v = x.new_empty(*lead, h + 2, 2 * w)
    _up_pairs_into(v[..., 1:-1, :], p[..., :-2], p[..., 1:-1], p[..., 2:], dim=-1, scale=1.0 / 64.0)
    v = v[..., :ow]
    v[..., :1, :] = v[..., 2:3, :] if h > 1 else v[..., 1:2, :]
    v[..., -1:, :] = v[..., -2:-1, :]
    out = x.new_empty(*lead, 2 * h, ow)
    _up_pairs_into(out, v[..., :-2, :], v[..., 1:-1, :], v[..., 2:, :], dim=-2)
    return out[..., :oh, :]


def gaussian_pyramid(x: torch.Tensor, levels: int | None = None) -> list[torch.Tensor]:
    """Gaussian pyramid ``[x, pyr_down(x), ...]`` of ``levels`` images (OpenCV's ``buildPyramid``).

    Args:
        x: image ``(B, C, H, W)``.
        levels: number of levels, clamped to the image's depth (see :func:`max_levels`); default all.

    Example:
        >>> [p.shape[-1] for p in gaussian_pyramid(torch.rand(1, 1, 8, 9))]
        [9, 5, 3, 2]
    """
    _check_image(x)
    n = _levels_for(x, levels)
    pyramid = [x]
    for _ in range(n - 1):
        pyramid.append(pyr_down(pyramid[-1]))
    return pyramid


def laplacian_pyramid(x: torch.Tensor, levels: int | None = None) -> list[torch.Tensor]:
    """Laplacian pyramid: ``G[l] - pyr_up(G[l+1])`` for each level, the coarsest Gaussian level last.

    Example:
        >>> x = torch.rand(1, 3, 17, 20)
        >>> torch.allclose(collapse_laplacian_pyramid(laplacian_pyramid(x)), x, atol=1e-6)
        True
    """
    gauss = gaussian_pyramid(x, levels)
    return _laplacian_from_gaussian(gauss)


def _laplacian_from_gaussian(gauss: list[torch.Tensor]) -> list[torch.Tensor]:
    lap = [g - pyr_up(g_next, tuple(g.shape[-2:])) for g, g_next in zip(gauss[:-1], gauss[1:])]
    lap.append(gauss[-1])
    return lap


def collapse_laplacian_pyramid(pyramid: list[torch.Tensor]) -> torch.Tensor:
    """Rebuild an image from its Laplacian pyramid (finest level first)."""
    if len(pyramid) == 0:
        raise ValueError("pyramid must hold at least one level, got an empty list")
    out = pyramid[-1]
    for level in reversed(pyramid[:-1]):
        out = level + pyr_up(out, tuple(level.shape[-2:]))
    return out


def _levels_for(x: torch.Tensor, levels: int | None) -> int:
    deepest = max_levels(*x.shape[-2:])
    if levels is None:
        return deepest
    if not isinstance(levels, int) or isinstance(levels, bool) or levels < 1:
        raise ValueError(f"levels must be a positive integer or None, got {levels!r}")
    return min(levels, deepest)


def pyramid_blend(images: torch.Tensor, weights: torch.Tensor, levels: int | None = None) -> torch.Tensor:
    """Blend N images with per-pixel weights in the Laplacian domain (equation 4 of the paper).

    ``L{R}^l = sum_k G{W_k}^l * L{I_k}^l``, then the pyramid ``L{R}`` is collapsed. With one level
    this is the plain per-pixel weighted average ``sum_k W_k I_k``.

    Args:
        images: ``(B, N, C, H, W)``.
        weights: ``(B, N, 1, H, W)``, normally non-negative and summing to one over N.
        levels: number of pyramid levels (clamped to the image's depth); default all.

    Returns:
        ``(B, C, H, W)``.

    Example:
        >>> imgs = torch.rand(2, 3, 1, 16, 16)
        >>> w = torch.softmax(torch.rand(2, 3, 1, 16, 16), dim=1)
        >>> pyramid_blend(imgs, w).shape
        torch.Size([2, 1, 16, 16])
    """
    check_tensor(images, "images")
    check_tensor(weights, "weights")
    check_shape(images, "images", "B,N,C,H,W")
    check_shape(weights, "weights", "B,N,1,H,W")
    check_float(images, "images")
    check_float(weights, "weights")
    b, n, c, h, w = images.shape
    if weights.shape[:2] != (b, n) or weights.shape[-2:] != (h, w):
        raise ValueError(
            f"weights {tuple(weights.shape)} must match images {tuple(images.shape)} in B, N, H and W"
        )
    depth = _levels_for(images.flatten(0, 1), levels)
    if depth == 1:
        return (images * weights).sum(1)
    # image and weight channels go down the pyramid together: one filter pass per level
    both = torch.cat([images, weights.to(images.dtype)], dim=2).flatten(0, 1)
    gauss = gaussian_pyramid(both, depth)
    lap = _laplacian_from_gaussian([g[:, :c] for g in gauss])
    blended = [
        (l_img.unflatten(0, (b, n)) * g[:, c:].unflatten(0, (b, n))).sum(1) for l_img, g in zip(lap, gauss)
    ]
    return collapse_laplacian_pyramid(blended)


class GaussianPyramid(nn.Module):
    """Module form of :func:`gaussian_pyramid`: ``(B, C, H, W)`` -> list of ``levels`` tensors.

    Example:
        >>> len(GaussianPyramid(levels=3)(torch.rand(1, 1, 32, 32)))
        3
    """

    def __init__(self, levels: int | None = None) -> None:
        super().__init__()
        self.levels = levels

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        return gaussian_pyramid(x, self.levels)


class LaplacianPyramid(nn.Module):
    """Module form of :func:`laplacian_pyramid`; :meth:`collapse` inverts it.

    Example:
        >>> lp = LaplacianPyramid(levels=4)
        >>> x = torch.rand(1, 3, 20, 30)
        >>> torch.allclose(lp.collapse(lp(x)), x, atol=1e-6)
        True
    """

    def __init__(self, levels: int | None = None) -> None:
        super().__init__()
        self.levels = levels

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        return laplacian_pyramid(x, self.levels)

    @staticmethod
    def collapse(pyramid: list[torch.Tensor]) -> torch.Tensor:
        return collapse_laplacian_pyramid(pyramid)


class PyramidBlend(nn.Module):
    """Module form of :func:`pyramid_blend`: ``(images (B,N,C,H,W), weights (B,N,1,H,W)) -> (B,C,H,W)``.

    Example:
        >>> blend = PyramidBlend()
        >>> imgs = torch.rand(1, 2, 3, 24, 24)
        >>> w = torch.full((1, 2, 1, 24, 24), 0.5)
        >>> torch.allclose(blend(imgs, w), imgs.mean(1), atol=1e-6)
        True
    """

    def __init__(self, levels: int | None = None) -> None:
        super().__init__()
        self.levels = levels

    def forward(self, images: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        return pyramid_blend(images, weights, self.levels)


__all__ = [
    "GaussianPyramid",
    "LaplacianPyramid",
    "PyramidBlend",
    "collapse_laplacian_pyramid",
    "gaussian_pyramid",
    "laplacian_pyramid",
    "max_levels",
    "pyr_down",
    "pyr_up",
    "pyramid_blend",
]
