"""Test-time adaptation: a few self-supervised steps of a stereo backend on the user's own stack.

No ground truth is needed: the loss is the photometric reconstruction of each left image from its
right image warped by the predicted disparity (:func:`~mestereo.losses.photometric_loss`, MADNet
2019) plus L1 towards the pixels where OpenCV's SGBM is left-right consistent, as proxy labels
(Tonioni et al. 2017). The backend given is left untouched: a copy is adapted and returned.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from tqdm import tqdm

from mestereo.losses import photometric_loss
from mestereo.pipeline import check_stack
from mestereo.stereo.sgbm import SGBMStereo


def proxy_labels(pairs: torch.Tensor, matcher: nn.Module | None = None) -> torch.Tensor:
    """SGBM's left-right-checked disparity ``(P, 1, H, W)`` of pairs ``(P, 2, 3, H, W)``, NaN where unsure."""
    if matcher is None:
        matcher = SGBMStereo()
    with torch.no_grad():
        return matcher(pairs.float()).to(pairs.dtype)


def adapt_backend(backend: nn.Module, stack: torch.Tensor, steps: int = 10, lr: float = 1e-4,
                  photometric: float = 1.0, proxy: float = 1.0, matcher: nn.Module | None = None,
                  progress: bool = True) -> nn.Module:
    """A copy of ``backend`` fine-tuned on ``stack`` ``(B, N, 2, 3, H, W)`` for ``steps`` Adam steps.

    Every exposure's pair is used. BatchNorm statistics stay frozen (the copy runs in eval mode,
    with gradients): a stack is far too small a batch to re-estimate them.

    Args:
        backend: a pair ``(P, 2, 3, H, W)`` -> disparity ``(P, 1, H, W)`` module with parameters.
        stack: the user's multi-exposure stereo stack.
        steps: number of adaptation steps (>= 1).
        lr: Adam's learning rate.
        photometric, proxy: weights of the reconstruction loss and of the L1 towards SGBM's pixels.
        matcher: the proxy-label matcher (default: :class:`~mestereo.stereo.SGBMStereo` with its defaults).
        progress: show a progress bar.

    Returns:
        The adapted copy, in eval mode.

    Example:
        >>> class Shift(nn.Module):  # a "network" whose one parameter is the disparity
        ...     def __init__(self):
        ...         super().__init__()
        ...         self.d = nn.Parameter(torch.tensor(1.0))
        ...     def forward(self, pair):
        ...         return self.d.expand(pair.shape[0], 1, *pair.shape[-2:])
        >>> x = torch.arange(48.0)
        >>> right = (0.5 + 0.4 * torch.sin(x / 4)).expand(1, 1, 1, 3, 16, 48)
        >>> stack = torch.cat([torch.roll(right, 3, dims=-1), right], dim=2)  # left = right moved by 3 px
        >>> net = Shift()
        >>> adapted = adapt_backend(net, stack, steps=100, lr=0.05, proxy=0.0, progress=False)
        >>> round(adapted.d.item()), net.d.item()  # the copy moved to the true shift, the original did not
        (3, 1.0)
    """
    check_stack(stack)
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not lr > 0 or photometric < 0 or proxy < 0:
        raise ValueError(f"need lr > 0 and non-negative weights, got lr={lr}, photometric={photometric}, proxy={proxy}")
    adapted = copy.deepcopy(backend).eval()
    parameters = [p for p in adapted.parameters() if p.requires_grad]
    if not parameters:
        raise ValueError("the backend has no trainable parameters to adapt (a classical matcher?)")
    pairs = stack.flatten(0, 1)
    labels = proxy_labels(pairs, matcher) if proxy > 0 else None
    optimizer = torch.optim.Adam(parameters, lr=lr)
    for _ in tqdm(range(int(steps)), desc="adapt", unit="step", disable=not progress, leave=False):
        disparity = adapted(pairs)
        loss = photometric * photometric_loss(pairs[:, 0], pairs[:, 1], disparity)
        if labels is not None:
            known = torch.isfinite(labels)
            if known.any():
                loss = loss + proxy * (disparity - labels.nan_to_num(0.0))[known].abs().mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    for p in adapted.parameters():
        p.grad = None
    return adapted
