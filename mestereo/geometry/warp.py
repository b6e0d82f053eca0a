"""Horizontal warping of the right view into the left one by a disparity map (rectified stereo)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mestereo._checks import check_float, check_shape, check_tensor


def warp_right_to_left(right: torch.Tensor, disparity: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample ``right`` at ``x - disparity(x)`` on every row: the right view seen from the left camera.

    Bilinear in ``x``, differentiable in both inputs. Returns the warped map ``(B, C, H, W)`` and a
    mask ``(B, 1, H, W)`` of the pixels whose sample lies inside the right view (elsewhere the
    warped values are zeros).

    Example:
        >>> right = torch.arange(5.0).view(1, 1, 1, 5)
        >>> warped, inside = warp_right_to_left(right, torch.ones(1, 1, 1, 5))
        >>> warped.flatten().tolist(), inside.flatten().tolist()
        ([0.0, 0.0, 1.0, 2.0, 3.0], [False, True, True, True, True])
    """
    check_tensor(right, "right")
    check_tensor(disparity, "disparity")
    check_shape(right, "right", "B,C,H,W")
    check_float(right, "right")
    b, _, h, w = right.shape
    check_shape(disparity, "disparity", "B,1,H,W", B=b, H=h, W=w)
    xs = torch.arange(w, device=right.device, dtype=right.dtype).view(1, 1, w) - disparity[:, 0]
    ys = torch.arange(h, device=right.device, dtype=right.dtype).view(1, h, 1).expand(b, h, w)
    grid = torch.stack([2 * xs / max(w - 1, 1) - 1, 2 * ys / max(h - 1, 1) - 1], dim=-1)
    warped = F.grid_sample(right, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    inside = ((xs >= 0) & (xs <= w - 1))[:, None]
    return warped, inside
