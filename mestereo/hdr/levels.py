"""The 256 levels of an 8-bit camera: weight tables, default responses, and reading a table between levels.

Every per-level table here is a ``(256,)`` or ``(256, C)`` tensor. :func:`lookup` reads it at
continuous levels ``z = 255 x`` by linear interpolation, so a table read at an integer level is that
entry (what OpenCV's ``LUT`` gives) and in between it is piecewise linear, hence differentiable in
both ``z`` and the table.
"""

from __future__ import annotations

import math

import torch

from mestereo._checks import check_float, check_tensor

LEVELS = 256
MIDDLE = LEVELS // 2
"""The level whose log response Debevec's calibration pins to 0."""
END_WEIGHT = 1e-6
"""Hat weight of levels 0 and 255 (OpenCV's): nearly no say, yet never a division by zero."""


def hat_weights(dtype: torch.dtype = torch.float32, device: torch.device | str | None = None) -> torch.Tensor:
    """Debevec's hat weights ``(256,)`` as OpenCV has them: ``z`` below 128, ``255 - z`` from 128, 1e-6 at 0 and 255.

    The ends are not exactly 0, so a pixel saturated (or black) in every exposure still gets a finite radiance.

    Example:
        >>> w = hat_weights(torch.float64)
        >>> w[0].item(), w[1].item(), w[127].item(), w[128].item(), w[254].item(), w[255].item()
        (1e-06, 1.0, 127.0, 127.0, 1.0, 1e-06)
    """
    z = torch.arange(LEVELS, dtype=dtype, device=device)
    w = torch.where(z < MIDDLE, z, LEVELS - 1 - z)
    w[0] = w[LEVELS - 1] = END_WEIGHT
    return w


def robertson_weights(dtype: torch.dtype = torch.float32, device: torch.device | str | None = None) -> torch.Tensor:
    """Robertson's weights ``(256,)``: a Gaussian bump ``exp(-(z/q - 2)^2)``, ``q = 255/4``, rescaled to 0 at both ends.

    Example:
        >>> w = robertson_weights()
        >>> round(w[0].item(), 6), round(w[255].item(), 6), round(w[127].item(), 3)
        (0.0, 0.0, 1.0)
    """
    z = torch.arange(LEVELS, dtype=torch.float64, device=device)
    e4 = math.exp(4.0)
    bump = torch.exp(-((z / ((LEVELS - 1) / 4.0) - 2.0) ** 2))
    return (bump * e4 / (e4 - 1.0) + 1.0 / (1.0 - e4)).clamp_min(0.0).to(dtype)


def linear_response(scale: float = 1.0, dtype: torch.dtype = torch.float32,
                    device: torch.device | str | None = None) -> torch.Tensor:
    """A linear camera response ``(256, 3)``: level ``z`` records radiance ``z * scale``.

    Example:
        >>> linear_response(1 / 128)[[0, 128, 255], 0]
        tensor([0.0000, 1.0000, 1.9922])
    """
    z = torch.arange(LEVELS, dtype=dtype, device=device) * scale
    return z[:, None].expand(LEVELS, 3).clone()


def lookup(table: torch.Tensor, z: torch.Tensor, channel_dim: int | None = None) -> torch.Tensor:
    """Read ``table`` at continuous levels ``z`` in [0, L - 1], linearly between neighbouring entries.

    Args:
        table: ``(L,)`` (one table for every value of ``z``) or ``(L, C)`` (one per channel), L >= 2
            entries for the levels 0 ... L - 1 (256 for 8-bit levels).
        z: levels of any shape; with an ``(L, C)`` table, ``z.shape[channel_dim] == C``.
        channel_dim: the dimension of ``z`` that indexes the table's channels (``(L, C)`` tables only).

    Returns:
        ``z``'s shape, differentiable in ``z`` (the table's slope) and in ``table``.

    Example:
        >>> lookup(torch.tensor([0.0, 10.0, 20.0]), torch.tensor([0.5, 1.0, 2.0]))
        tensor([ 5., 10., 20.])
    """
    low = z.detach().floor().clamp(0, table.shape[0] - 2)
    frac = z - low
    index = low.long()
    if table.ndim == 1:
        lo, hi = table[index], table[index + 1]
    else:
        dim = channel_dim % z.ndim
        # move the channel axis last, gather per channel, move it back
        idx = index.movedim(dim, -1)
        chans = torch.arange(table.shape[1], device=z.device)
        lo = table[idx, chans].movedim(-1, dim)
        hi = table[idx + 1, chans].movedim(-1, dim)
    return lo + (hi - lo) * frac


def check_response(response: object, name: str = "response", zero_black: bool = False) -> torch.Tensor:
    """A camera response: a ``(256, 3)`` float tensor of finite radiances > 0 (its log is taken).

    ``zero_black``: level 0 may also be 0, as in OpenCV's default Robertson response ``z / 128``
    (Robertson's merge reads the response itself, not its log, and gives level 0 no weight).
    """
    check_tensor(response, name)
    check_float(response, name)
    if tuple(response.shape) != (LEVELS, 3):
        raise ValueError(f"{name} must have shape (256, 3) (radiance per level, RGB), got {tuple(response.shape)}")
    if not torch.compiler.is_compiling():
        values = response.detach()
        ok = torch.isfinite(values) & (values > 0)
        if zero_black:
            ok[0] |= values[0] == 0
        if not ok.all():
            level = int((~ok).any(dim=1).nonzero()[0])
            also = " (level 0 may be 0)" if zero_black else ""
            raise ValueError(f"{name} must be finite and > 0 at every level{also}, got {response[level].tolist()} "
                             f"at level {level}")
    return response


def check_times(times: object, n: int, batch: int | None, like: torch.Tensor, name: str = "times") -> torch.Tensor:
    """Exposure times in seconds, ``(N,)`` or ``(B, N)``, finite and > 0 -> ``(B or 1, N)`` in ``like``'s dtype."""
    if not isinstance(times, torch.Tensor):
        try:
            times = torch.as_tensor(times, dtype=torch.float64)
        except (TypeError, ValueError, RuntimeError):
            raise TypeError(f"{name} must be a tensor or a sequence of numbers, got {type(times).__name__}") from None
    if times.ndim not in (1, 2) or times.shape[-1] != n or (times.ndim == 2 and times.shape[0] not in (1, batch)):
        want = f"({n},)" if batch is None else f"({n},) or ({batch}, {n})"
        raise ValueError(f"{name} must have one time per exposure, shape {want}, got {tuple(times.shape)}")
    if not torch.compiler.is_compiling():
        bad = ~(torch.isfinite(times) & (times > 0))
        if bad.any():
            raise ValueError(f"{name} must be finite and > 0 (seconds), got {times.tolist()}")
    return times.to(device=like.device, dtype=like.dtype).reshape(-1, n)
