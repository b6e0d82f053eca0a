"""Training loss for disparity maps: the DenseDepth-style L1 + SSIM + gradient term, on valid pixels only.

DenseDepth (Alhashim & Wonka, 2018), on which the paper's training builds, combines a point-wise L1
term, an image-gradient term and a structural (SSIM) term. Here each term is computed per sample on
the pixels whose ground truth is valid (finite, > 0, and inside ``valid`` when given), so that an
occluded or unknown pixel never pulls the prediction, and the batch loss is the mean over samples:
the same loss whether a batch is seen by one process or split over several (distributed training).
"""

from __future__ import annotations

import torch
from kornia.metrics import ssim as kornia_ssim
from torch import nn

from mestereo._checks import check_float, check_same_sizes, check_shape, check_tensor
from mestereo.geometry.warp import warp_right_to_left

TERMS = ("l1", "ssim", "grad")


def _check_maps(pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None) -> None:
    check_tensor(pred, "pred")
    check_shape(pred, "pred", "B,1,H,W")
    check_float(pred, "pred")
    check_tensor(gt, "gt")
    check_shape(gt, "gt", "B,1,H,W")
    check_same_sizes(pred, "pred", gt, "gt", range(4))
    if valid is not None:
        check_tensor(valid, "valid")
        check_shape(valid, "valid", "B,1,H,W")
        check_same_sizes(pred, "pred", valid, "valid", range(4))


def disparity_loss_terms(
    pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None, ssim_window: int = 7
) -> dict[str, torch.Tensor]:
    """The three terms per sample, each ``(B,)``, on valid pixels only.

    - ``l1``: mean ``|pred - gt|`` (pixels of disparity);
    - ``grad``: mean ``|d/dx (pred - gt)| + |d/dy (pred - gt)|`` over neighbour pairs that are both valid;
    - ``ssim``: mean ``(1 - SSIM) / 2`` over valid pixels, SSIM (``kornia.metrics.ssim``) of the two maps
      divided by the sample's largest valid ground truth (SSIM's constants assume a [0, 1] range);
      invalid ground-truth pixels are filled with the prediction itself (a stop-gradient: no gradient
      flows through the fill), so they hold no error of their own in the windows they fall in (an
      unknown pixel next to known ones still gets a little gradient, through the SSIM windows centred
      on its known neighbours).

    A sample without a valid pixel contributes 0 to every term.

    Args:
        pred: predicted disparity ``(B, 1, H, W)``, finite.
        gt: ground-truth disparity ``(B, 1, H, W)``, NaN (or inf, or <= 0) where unknown.
        valid: optional boolean mask ``(B, 1, H, W)`` further restricting the pixels.
        ssim_window: side of SSIM's Gaussian window (odd).

    Example:
        >>> gt = torch.full((2, 1, 8, 10), 4.0); gt[:, :, :, :2] = float("nan")
        >>> terms = disparity_loss_terms(gt.nan_to_num(4.0) + 1.0, gt)
        >>> terms["l1"]
        tensor([1., 1.])
    """
    _check_maps(pred, gt, valid)
    mask = torch.isfinite(gt) & (gt > 0)
    if valid is not None:
        mask = mask & valid.bool()
    weight = mask.to(pred.dtype)
    count = weight.sum(dim=(1, 2, 3))
    safe_gt = torch.where(mask, gt, pred.detach())
    error = pred - safe_gt

    l1 = (error.abs() * weight).sum(dim=(1, 2, 3)) / count.clamp_min(1)

    pair_x = weight[..., :, 1:] * weight[..., :, :-1]
    pair_y = weight[..., 1:, :] * weight[..., :-1, :]
    grad_x = (error[..., :, 1:] - error[..., :, :-1]).abs() * pair_x
    grad_y = (error[..., 1:, :] - error[..., :-1, :]).abs() * pair_y
    grad = grad_x.sum(dim=(1, 2, 3)) / pair_x.sum(dim=(1, 2, 3)).clamp_min(1) + grad_y.sum(
        dim=(1, 2, 3)
    ) / pair_y.sum(dim=(1, 2, 3)).clamp_min(1)

    scale = torch.where(mask, gt, torch.zeros_like(gt)).amax(dim=(1, 2, 3), keepdim=True).clamp_min(1e-6)
    similarity = kornia_ssim(pred / scale, safe_gt / scale, ssim_window, max_val=1.0)
    ssim = ((1 - similarity) / 2 * weight).sum(dim=(1, 2, 3)) / count.clamp_min(1)
    return {"l1": l1, "ssim": ssim, "grad": grad}


def disparity_loss(
    pred: torch.Tensor,
    gt: torch.Tensor,
    valid: torch.Tensor | None = None,
    *,
    l1: float = 1.0,
    ssim: float = 1.0,
    grad: float = 1.0,
    ssim_window: int = 7,
) -> torch.Tensor:
    """Weighted sum of :func:`disparity_loss_terms`, averaged over the batch: a scalar.

    Example:
        >>> gt = torch.rand(2, 1, 16, 16) * 10 + 1
        >>> float(disparity_loss(gt.clone(), gt))
        0.0
    """
    terms = disparity_loss_terms(pred, gt, valid, ssim_window)
    weights = {"l1": l1, "ssim": ssim, "grad": grad}
    return sum(weights[k] * terms[k] for k in TERMS).mean()


class DisparityLoss(nn.Module):
    """Module form of :func:`disparity_loss`; ``forward(pred, gt, valid=None)`` -> scalar.

    ``terms(pred, gt, valid)`` gives the batch means of the three terms and their weighted sum
    (``"loss"``), for logging.

    Example:
        >>> loss = DisparityLoss(l1=1.0, ssim=0.0, grad=1.0)
        >>> gt = torch.rand(1, 1, 12, 12) + 1
        >>> loss(gt + 0.5, gt)  # a constant offset: L1 only, no gradient error
        tensor(0.5000)
    """

    def __init__(self, l1: float = 1.0, ssim: float = 1.0, grad: float = 1.0, ssim_window: int = 7) -> None:
        super().__init__()
        for name, value in (("l1", l1), ("ssim", ssim), ("grad", grad)):
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0 (a loss weight), got {value}")
        if ssim_window < 1 or ssim_window % 2 == 0:
            raise ValueError(f"ssim_window must be a positive odd number, got {ssim_window}")
        self.weights = {"l1": float(l1), "ssim": float(ssim), "grad": float(grad)}
        self.ssim_window = int(ssim_window)

    def terms(self, pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        per_sample = disparity_loss_terms(pred, gt, valid, self.ssim_window)
        out = {k: v.mean() for k, v in per_sample.items()}
        out["loss"] = sum(self.weights[k] * out[k] for k in TERMS)
        return out

    def forward(self, pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        return self.terms(pred, gt, valid)["loss"]


def sequence_loss(estimates: torch.Tensor, gt: torch.Tensor, gamma: float = 0.9) -> torch.Tensor:
    """Deep supervision of iterative estimates: ``sum_i gamma**(S - i) * L1(estimate_i)`` on valid pixels.

    ``estimates`` ``(S, B, 1, H, W)`` are the ``S`` estimates before the final output, coarsest first
    (the final output, weight ``gamma**0``, has its own loss); RAFT-Stereo's weighting, so the later,
    finer estimates count most. ``gt`` ``(B, 1, H, W)``, NaN or <= 0 where unknown.

    Example:
        >>> gt = torch.full((1, 1, 2, 2), 4.0)
        >>> float(sequence_loss(torch.stack([gt + 1, gt + 2]), gt, gamma=0.5))  # 0.25 * 1 + 0.5 * 2
        1.25
    """
    if estimates.ndim != 5 or estimates.shape[1:] != gt.shape:
        raise ValueError(f"estimates must have shape (S, *{tuple(gt.shape)}), got {tuple(estimates.shape)}")
    if not 0 < gamma <= 1:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    valid = torch.isfinite(gt) & (gt > 0)
    count = valid.sum().clamp_min(1)
    errors = torch.where(valid, (estimates - gt.nan_to_num(0.0)).abs(), torch.zeros_like(estimates))
    weights = gamma ** torch.arange(len(estimates), 0, -1, device=gt.device, dtype=estimates.dtype)
    return (weights * errors.flatten(1).sum(1)).sum() / count


def photometric_loss(left: torch.Tensor, right: torch.Tensor, disparity: torch.Tensor, alpha: float = 0.85,
                     window: int = 3) -> torch.Tensor:
    """Self-supervision without ground truth: how well the right image warped by ``disparity`` rebuilds the left.

    ``alpha * (1 - SSIM) / 2 + (1 - alpha) * |left - warped|`` (SSIM over ``window`` x ``window``, the
    mean over channels), averaged over the pixels whose match lies inside the right view (MADNet's
    reconstruction loss). ``left``, ``right`` ``(B, C, H, W)`` in [0, 1], ``disparity`` ``(B, 1, H, W)`` pixels.

    Example:
        >>> right = torch.rand(1, 3, 8, 16)
        >>> left = torch.roll(right, 2, dims=-1)
        >>> float(photometric_loss(left, right, torch.full((1, 1, 8, 16), 2.0))) < 0.05
        True
    """
    check_tensor(left, "left")
    check_shape(left, "left", "B,C,H,W")
    check_same_sizes(left, "left", right, "right", range(4))
    if not 0 <= alpha <= 1:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    warped, inside = warp_right_to_left(right, disparity)
    similarity = kornia_ssim(left, warped, window, max_val=1.0)
    error = alpha * (1 - similarity) / 2 + (1 - alpha) * (left - warped).abs()
    mask = inside.to(error.dtype)
    return (error.mean(1, keepdim=True) * mask).sum() / mask.sum().clamp_min(1)
