"""Disparity to metric depth for a rectified stereo rig: ``Z = baseline * focal / (d + doffs)``."""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_tensor

CameraValue = float | torch.Tensor


def per_sample(value: CameraValue, like: torch.Tensor, name: str) -> torch.Tensor:
    """A camera parameter as a tensor that broadcasts against ``like`` (``(B, ...)``).

    A Python number or a 0-d / one-element tensor is shared by the whole batch; a ``(B,)`` tensor
    gives one value per sample and is viewed as ``(B, 1, ..., 1)``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, torch.Tensor)):
        raise TypeError(f"{name} must be a number or a tensor, got {type(value).__name__}")
    t = torch.as_tensor(value, dtype=like.dtype, device=like.device)
    if t.numel() == 1:
        return t.reshape(())
    if t.ndim == 1 and like.ndim >= 1 and t.shape[0] == like.shape[0]:
        return t.reshape(-1, *([1] * (like.ndim - 1)))
    raise ValueError(
        f"{name} must be a scalar or have shape (B,) with B={like.shape[0] if like.ndim else 1}, "
        f"got shape {tuple(t.shape)}"
    )


def disparity_to_depth(
    disparity: torch.Tensor, baseline: CameraValue, focal: CameraValue, doffs: CameraValue = 0.0
) -> torch.Tensor:
    r"""Depth of every pixel from its disparity: :math:`Z = b f / (d + d_{offs})`.

    ``baseline`` sets the unit of the depth (Middlebury gives millimetres), ``focal`` is the focal
    length in pixels of the disparity's resolution, and ``doffs`` the x-difference of the two
    principal points (Middlebury's ``doffs``; 0 for a rig rectified to a common principal point).
    Unlike :func:`kornia.geometry.depth.depth_from_disparity`, which adds ``1e-8`` to the
    denominator, pixels where ``d + doffs <= 0`` (no finite depth in front of the camera) and NaN
    disparities (holes) give NaN, so an invalid pixel stays visibly invalid. ``+inf`` disparity gives
    depth 0. The gradient is finite everywhere: a NaN pixel gets a zero gradient.

    Args:
        disparity: ``(B, 1, H, W)`` (or any ``(B, ...)``) float disparity in pixels.
        baseline: distance between the camera centres; a number, a 0-d tensor or ``(B,)``.
        focal: focal length in pixels; a number, a 0-d tensor or ``(B,)``.
        doffs: principal point offset in pixels; a number, a 0-d tensor or ``(B,)``.

    Returns:
        depth with the shape, dtype and device of ``disparity``.

    Example:
        >>> disparity_to_depth(torch.tensor([[[[2.0, 0.0, float("nan")]]]]), baseline=0.5, focal=100.0)
        tensor([[[[25., nan, nan]]]])
    """
    check_tensor(disparity, "disparity")
    check_float(disparity, "disparity")
    b = per_sample(baseline, disparity, "baseline")
    f = per_sample(focal, disparity, "focal")
    denom = disparity + per_sample(doffs, disparity, "doffs")
    positive = denom > 0
    # Divide by a safe value where the result is discarded, so its gradient is 0 rather than NaN.
    safe = torch.where(positive, denom, torch.ones_like(denom))
    return torch.where(positive, b * f / safe, torch.full_like(denom, float("nan")))


class DisparityToDepth(nn.Module):
    """Module form of :func:`disparity_to_depth`: one tensor in, one out, so it composes in ``nn.Sequential``.

    The camera parameters are buffers: they follow ``.to(device/dtype)`` and are saved in the
    ``state_dict``, and nothing here is learned. Numbers are stored in float64 and cast to the
    disparity's dtype in :meth:`forward`, so float64 input is computed with the exact constants and
    float32 input as :func:`disparity_to_depth` computes it; a tensor keeps its floating dtype. For a
    device without float64 (Apple's MPS), ``.float()`` the module before moving it there.

    Args:
        baseline: distance between the camera centres (sets the depth unit), scalar or ``(B,)``.
        focal: focal length in pixels, scalar or ``(B,)``.
        doffs: principal point offset in pixels, scalar or ``(B,)``.

    Shape:
        - Input: disparity ``(B, 1, H, W)``.
        - Output: depth ``(B, 1, H, W)``, NaN where ``d + doffs <= 0`` or ``d`` is NaN.

    Example:
        >>> to_depth = DisparityToDepth(baseline=193.001, focal=994.978, doffs=31.086)
        >>> model = nn.Sequential(nn.Identity(), to_depth)
        >>> model(torch.full((1, 1, 2, 2), 40.0)).shape
        torch.Size([1, 1, 2, 2])
    """

    baseline: torch.Tensor
    focal: torch.Tensor
    doffs: torch.Tensor

    def __init__(self, baseline: CameraValue, focal: CameraValue, doffs: CameraValue = 0.0) -> None:
        super().__init__()
        for name, value in (("baseline", baseline), ("focal", focal), ("doffs", doffs)):
            if isinstance(value, bool) or not isinstance(value, (int, float, torch.Tensor)):
                raise TypeError(f"{name} must be a number or a tensor, got {type(value).__name__}")
            # float64, not the default float32: the digits a float64 input needs cannot be restored by .double()
            tensor = torch.as_tensor(value, dtype=None if isinstance(value, torch.Tensor) else torch.float64)
            self.register_buffer(name, tensor.clone() if tensor.is_floating_point() else tensor.double())

    def forward(self, disparity: torch.Tensor) -> torch.Tensor:
        return disparity_to_depth(disparity, self.baseline, self.focal, self.doffs)

    def extra_repr(self) -> str:
        return f"baseline={self.baseline.tolist()}, focal={self.focal.tolist()}, doffs={self.doffs.tolist()}"
