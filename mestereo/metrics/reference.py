"""A prediction against a reference method (SGBM) on the same ground truth: where it helps, where it harms."""

from __future__ import annotations

import torch

from mestereo.metrics._reduce import masked_mean
from mestereo.metrics.bad_pixels import bad_pixel_rate, check_maps, is_bad, known_gt

#: Keys of :func:`help_harm`.
HELP_HARM_KEYS = ("help_rate", "harm_rate", "bad3_reference_holes")


def help_harm(
    pred: torch.Tensor, reference: torch.Tensor, gt: torch.Tensor, threshold: float = 3.0
) -> dict[str, torch.Tensor]:
    """Help and harm rates of ``pred`` against ``reference``, and ``pred``'s bad-3 on the reference's holes.

    On the pixels where the ground truth is known and the reference has a value (not NaN):

    - ``help_rate``: share where the reference is wrong (off by > ``threshold`` px) and ``pred``
      right (a value within ``threshold``);
    - ``harm_rate``: share where the reference is right and ``pred`` wrong (off, or a hole).

    ``help_rate - harm_rate`` is the reference's bad-3 minus ``pred``'s on those pixels.
    ``bad3_reference_holes``: ``pred``'s bad-3 on the known pixels where the reference has a hole.
    NaN where a region is empty.

    Args:
        pred: ``(B, 1, H, W)`` disparity, NaN at holes.
        reference: ``(B, 1, H, W)`` the reference's disparity, NaN at its holes.
        gt: ``(B, 1, H, W)`` ground truth, NaN/inf/<= 0 unknown.
        threshold: pixels.

    Returns:
        dict of :data:`HELP_HARM_KEYS` to ``(B,)`` tensors.

    Example:
        >>> gt = torch.full((1, 1, 1, 5), 10.0)
        >>> ref = torch.tensor([[[[20.0, 10.0, 10.0, 10.0, float("nan")]]]])
        >>> pred = torch.tensor([[[[10.0, 20.0, 10.0, 10.0, 10.0]]]])
        >>> {k: v.item() for k, v in help_harm(pred, ref, gt).items()}
        {'help_rate': 0.25, 'harm_rate': 0.25, 'bad3_reference_holes': 0.0}
    """
    check_maps(pred=pred, reference=reference, gt=gt)
    matched = known_gt(gt) & ~torch.isnan(reference)
    pred_bad, ref_bad = is_bad(pred, gt, threshold), is_bad(reference, gt, threshold)
    return {
        "help_rate": masked_mean((ref_bad & ~pred_bad).to(torch.float32), matched),
        "harm_rate": masked_mean((~ref_bad & pred_bad).to(torch.float32), matched),
        "bad3_reference_holes": bad_pixel_rate(pred, gt, threshold, torch.isnan(reference)),
    }
