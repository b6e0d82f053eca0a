"""Local cost lookup: the correlation volume read in a small radius around the current disparity estimate."""

from __future__ import annotations

import torch

from mestereo._checks import check_float, check_integer, check_shape, check_tensor


def lookup_cost(volume: torch.Tensor, disparity: torch.Tensor, radius: int) -> torch.Tensor:
    """Scores of ``volume`` at ``disparity + k`` for ``k = -radius ... radius``, linear between candidates.

    Candidate ``c`` of the volume scores disparity ``c`` (in the volume's pixels); a position outside
    ``[0, D - 1]`` scores 0. Differentiable in the volume and in the disparity (through the
    interpolation weights), the lookup RAFT-Stereo's refinement iterates on.

    Args:
        volume: ``(B, D, H, W)`` matching scores.
        disparity: ``(B, 1, H, W)`` current estimate, in candidate steps.
        radius: non-negative integer.

    Returns:
        ``(B, 2 * radius + 1, H, W)``.

    Example:
        >>> volume = torch.arange(5.0).view(1, 5, 1, 1)
        >>> lookup_cost(volume, torch.full((1, 1, 1, 1), 1.5), 1).flatten()
        tensor([0.5000, 1.5000, 2.5000])
    """
    for name, x in (("volume", volume), ("disparity", disparity)):
        check_tensor(x, name)
        check_float(x, name)
    check_shape(volume, "volume", "B,D,H,W")
    b, d, h, w = volume.shape
    check_shape(disparity, "disparity", "B,1,H,W", B=b, H=h, W=w)
    radius = check_integer(radius, "radius", minimum=0)
    offsets = torch.arange(-radius, radius + 1, device=volume.device, dtype=volume.dtype).view(1, -1, 1, 1)
    position = disparity + offsets  # (B, 2r+1, H, W)
    low = position.detach().floor()
    frac = position - low
    padded = torch.nn.functional.pad(volume, (0, 0, 0, 0, 1, 1))  # a zero candidate on each side
    low_index = (low + 1).clamp(0, d + 1).long()
    high_index = (low + 2).clamp(0, d + 1).long()
    # beyond the padding every lookup reads a zero candidate
    inside_low = (low >= -1) & (low <= d)
    inside_high = (low + 1 >= -1) & (low + 1 <= d)
    v_low = padded.gather(1, low_index) * inside_low
    v_high = padded.gather(1, high_index) * inside_high
    return v_low * (1 - frac) + v_high * frac
