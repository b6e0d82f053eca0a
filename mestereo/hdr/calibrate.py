"""Debevec & Malik's camera-response recovery, exactly as OpenCV's ``createCalibrateDebevec(..., random=False)``.

For each channel, with ``g(z) = ln f^-1(z)`` the log radiance a level records and ``ln E_i`` the log
irradiance at sample point ``i``, least squares over

- data terms ``w(z_ij) (g(z_ij) - ln E_i) = w(z_ij) ln t_j`` for every point ``i`` and exposure ``j``,
- the anchor ``g(128) = 0``,
- smoothness ``lambda w(z) (g(z-1) - 2 g(z) + g(z+1)) = 0`` for ``z = 1 ... 254``,

with Debevec's hat weights :func:`~mestereo.hdr.levels.hat_weights`. The sample points lie on
OpenCV's grid (:func:`sample_grid`). The response returned is ``exp(g)``.
"""

from __future__ import annotations

import math

import torch

from mestereo._checks import check_shape, check_tensor
from mestereo.hdr.levels import LEVELS, MIDDLE, check_times, hat_weights


def sample_grid(height: int, width: int, samples: int) -> tuple[torch.Tensor, torch.Tensor]:
    """OpenCV's regular grid of Debevec sample points: ``(rows, cols)``, each ``(P,)`` long, P <= ``samples``.

    ``nx = floor(sqrt(samples W / H))`` columns and ``ny = samples // nx`` rows of points, spaced
    ``W // nx`` and ``H // ny`` apart from half a step in; points outside the image are dropped.

    Example:
        >>> rows, cols = sample_grid(500, 741, 70)
        >>> rows.numel(), rows[:2].tolist(), cols[:2].tolist()
        (70, [35, 106], [37, 37])
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    nx = int(math.sqrt(samples * width / height))
    ny = samples // nx if nx > 0 else 0
    if nx < 1 or ny < 1:
        raise ValueError(f"samples = {samples} gives an empty sample grid on a {height}x{width} image "
                         f"({nx} columns, {ny} rows); use more samples")
    step_x, step_y = width // nx, height // ny
    cols = step_x // 2 + step_x * torch.arange(nx)
    rows = step_y // 2 + step_y * torch.arange(ny)
    cols, rows = torch.meshgrid(cols, rows, indexing="ij")  # x outer, y inner, as OpenCV lists them
    keep = (cols < width) & (rows < height)
    return rows[keep], cols[keep]


def calibrate_debevec(stack_u8: torch.Tensor, times, samples: int = 70, smoothness: float = 10.0) -> torch.Tensor:
    """Recover the camera response from an exposure stack (Debevec & Malik 1997), as OpenCV does.

    Equal to ``cv2.createCalibrateDebevec(samples, smoothness, random=False).process(images, times)``:
    the same sample points, weights and equations, solved in float64. OpenCV solves in float32,
    where its anchor row (weight 1 beside rows weighted up to ``128 lambda``) is met only to a few
    hundredths, so its curve can sit a near-constant 0.01 - 0.05 off ``g(128) = 0``; shifted back
    onto its own anchor it agrees with this one to a few 1e-4 in log.

    Args:
        stack_u8: ``(N, 3, H, W)`` uint8 RGB exposures of one static scene.
        times: ``(N,)`` exposure times in seconds, > 0.
        samples: number of grid sample points (OpenCV's ``samples``).
        smoothness: weight of the second-difference smoothness terms (OpenCV's ``lambda``).

    Returns:
        ``(256, 3)`` float32 response: the radiance (up to one scale per channel, level 128 -> 1) that
        each level records, RGB.

    Raises:
        TypeError: ``stack_u8`` is not uint8.
        ValueError: wrong shapes, times not positive or not one per exposure, too few samples.

    Example:
        >>> stack = (torch.rand(3, 3, 20, 30) * 255).to(torch.uint8)
        >>> response = calibrate_debevec(stack, [0.25, 1.0, 4.0])
        >>> response.shape, response[128].tolist()
        (torch.Size([256, 3]), [1.0, 1.0, 1.0])
    """
    check_tensor(stack_u8, "stack_u8")
    if stack_u8.dtype != torch.uint8:
        raise TypeError(f"stack_u8 must be a uint8 tensor (8-bit levels), got dtype {stack_u8.dtype}")
    check_shape(stack_u8, "stack_u8", "N,3,H,W")
    n, _, height, width = stack_u8.shape
    log_t = check_times(times, n, None, torch.zeros((), dtype=torch.float64), "times")[0].log()
    if not smoothness >= 0:
        raise ValueError(f"smoothness must be >= 0, got {smoothness}")
    rows, cols = sample_grid(height, width, samples)
    p = rows.numel()
    w = hat_weights(torch.float64)

    z = stack_u8[:, :, rows, cols].permute(1, 2, 0).long().cpu()  # (3, P, N): level of point i in exposure j
    wz = w[z]
    a = torch.zeros(3, p * n + LEVELS + 1, LEVELS + p, dtype=torch.float64)
    b = torch.zeros(3, a.shape[1], dtype=torch.float64)
    eq = torch.arange(p * n).reshape(p, n)
    point = torch.arange(p)[:, None].expand(p, n)
    for c in range(3):
        a[c, eq, z[c]] = wz[c]
        a[c, eq, LEVELS + point] = -wz[c]
        b[c, : p * n] = (wz[c] * log_t).reshape(-1)
    a[:, p * n, MIDDLE] = 1.0
    k = p * n + 1 + torch.arange(LEVELS - 2)
    level = torch.arange(LEVELS - 2)
    smooth = smoothness * w[1 : LEVELS - 1]
    a[:, k, level] = smooth
    a[:, k, level + 1] = -2.0 * smooth
    a[:, k, level + 2] = smooth
    solution = torch.linalg.lstsq(a, b[..., None]).solution[:, :LEVELS, 0]  # (3, 256)
    return solution.exp().T.to(torch.float32).contiguous().to(stack_u8.device)
