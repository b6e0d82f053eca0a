"""Radiance maps from an exposure stack: Debevec's and Robertson's merges, equal to OpenCV's at integer levels.

A stack value ``x`` in [0, 1] is the level ``z = 255 x``. At integer levels the merges read their
tables exactly as OpenCV's ``LUT`` does; in between, the log response and the weights are read
linearly (:func:`~mestereo.hdr.levels.lookup`), so the merge is differentiable in the stack and in
the response.

Debevec (``cv2.createMergeDebevec``): per pixel, with ``w_j`` the mean over RGB of the hat weights
of exposure ``j``, ``ln E_c = sum_j w_j (g_c(z_jc) - ln t_j) / sum_j w_j`` where ``g = ln response``.
A pixel saturated (or black) in every exposure has only the tiny end weights, equal for all
exposures, and gets ``exp(mean_j (g(255) - ln t_j))``: finite, the brightest radiance the stack can
tell apart (the darkest for black).

Robertson (``cv2.createMergeRobertson``): per channel, with Robertson's weights ``w``,
``E_c = sum_j t_j w(z_jc) response_c(z_jc) / sum_j t_j^2 w(z_jc)``; those weights are 0 at levels 0
and 255, so a pixel saturated or black in every exposure gets 0.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from mestereo._checks import check_float, check_range, check_shape, check_tensor
from mestereo.hdr.levels import (
    LEVELS,
    MIDDLE,
    check_response,
    check_times,
    hat_weights,
    linear_response,
    lookup,
    robertson_weights,
)

METHODS = ("debevec", "robertson")
MIN_STEP = 1e-4
"""Smallest log-response step between neighbouring levels that a learnable response starts from."""


def _check_stack(stack: object) -> torch.Tensor:
    check_tensor(stack, "stack")
    check_float(stack, "stack")
    check_shape(stack, "stack", "B,N,3,H,W")
    check_range(stack, "stack", 0.0, 1.0)
    return stack


def default_response(method: str = "debevec") -> torch.Tensor:
    """OpenCV's response when none is given: Debevec ``z`` (level 0 as level 1), Robertson ``z / 128``.

    Example:
        >>> default_response("debevec")[:3, 0], default_response("robertson")[128, 0]
        (tensor([1., 1., 2.]), tensor(1.))
    """
    if method == "debevec":
        response = linear_response()
        response[0] = response[1]
        return response
    if method == "robertson":
        return linear_response(1.0 / MIDDLE)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def _debevec(stack: torch.Tensor, log_t: torch.Tensor, log_g: torch.Tensor) -> torch.Tensor:
    z = stack * (LEVELS - 1)
    w = lookup(hat_weights(stack.dtype, stack.device), z).mean(dim=2, keepdim=True)  # (B, N, 1, H, W)
    log_e = lookup(log_g, z, channel_dim=2) - log_t
    return torch.exp((w * log_e).sum(1) / w.sum(1))


def _robertson(stack: torch.Tensor, times: torch.Tensor, response: torch.Tensor) -> torch.Tensor:
    z = stack * (LEVELS - 1)
    w = lookup(robertson_weights(stack.dtype, stack.device), z)
    num = (times * w * lookup(response, z, channel_dim=2)).sum(1)
    den = (times * times * w).sum(1)
    # OpenCV's 1 / 0 is 0: no usable exposure, no radiance
    return torch.where(den > 0, num / den.clamp_min(torch.finfo(den.dtype).tiny), torch.zeros_like(num))


def _prepare(stack, times, response, method):
    stack = _check_stack(stack)
    times = check_times(times, stack.shape[1], stack.shape[0], stack, "times")[:, :, None, None, None]
    if response is None:
        response = default_response(method)
    else:
        response = check_response(response, zero_black=method == "robertson")
    return stack, times, response.to(device=stack.device, dtype=stack.dtype)


def merge_debevec(stack: torch.Tensor, times, response: torch.Tensor | None = None) -> torch.Tensor:
    """Debevec's radiance merge, equal to ``cv2.createMergeDebevec().process(images, times, response)``.

    Args:
        stack: ``(B, N, 3, H, W)`` exposures in [0, 1] (8-bit levels / 255, e.g. from
            :func:`mestereo.image.to_unit_float`), RGB.
        times: exposure times in seconds, ``(N,)`` or ``(B, N)``, > 0.
        response: ``(256, 3)`` camera response (radiance per level, > 0), e.g. from
            :func:`~mestereo.hdr.calibrate_debevec`; ``None`` is OpenCV's default (linear).

    Returns:
        ``(B, 3, H, W)`` linear radiance (> 0), in the response's units per second.

    Example:
        >>> stack = torch.rand(2, 3, 3, 8, 10)
        >>> merge_debevec(stack, [0.25, 1.0, 4.0]).shape
        torch.Size([2, 3, 8, 10])
    """
    stack, times, response = _prepare(stack, times, response, "debevec")
    return _debevec(stack, times.log(), response.log())


def merge_robertson(stack: torch.Tensor, times, response: torch.Tensor | None = None) -> torch.Tensor:
    """Robertson's radiance merge, equal to ``cv2.createMergeRobertson().process(images, times, response)``.

    Same arguments as :func:`merge_debevec`, except that the response may be 0 at level 0 (it has no
    weight there); ``None`` is OpenCV's default response ``z / 128``. Pixels with no usable exposure
    (every one saturated or black) are 0.

    Example:
        >>> merge_robertson(torch.full((1, 2, 3, 1, 1), 128 / 255), [1.0, 2.0]).flatten()
        tensor([0.6000, 0.6000, 0.6000])
    """
    stack, times, response = _prepare(stack, times, response, "robertson")
    return _robertson(stack, times, response)


def monotone_log_response(raw: torch.Tensor, anchor: torch.Tensor | float = 0.0) -> torch.Tensor:
    """A strictly increasing log response ``(256, C)`` from unconstrained steps ``raw`` ``(255, C)``.

    ``g(z + 1) - g(z) = softplus(raw[z]) > 0``, shifted so that ``g(128) = anchor``.

    Example:
        >>> g = monotone_log_response(torch.zeros(255, 3))
        >>> g.shape, g[128].tolist(), bool((g.diff(dim=0) > 0).all())
        (torch.Size([256, 3]), [0.0, 0.0, 0.0], True)
    """
    steps = F.softplus(raw)
    g = torch.cat([torch.zeros_like(steps[:1]), steps.cumsum(0)])
    return g - g[MIDDLE] + anchor


def _black_stand_in(response: torch.Tensor) -> torch.Tensor:
    """``response`` with a level 0 of 0 (Robertson's ``z / 128``) read as half of level 1, so that its log is finite.

    Level 0 stands for every radiance below level 1's, down to none; half of level 1's is inside that
    range (for ``z / 128``: 1/256, where a rounding linear camera passes from level 0 to level 1).
    Robertson's weight at level 0 is 0, so merges at 8-bit levels do not change.
    """
    response = response.clone()
    response[0] = torch.where(response[0] > 0, response[0], response[1] / 2)
    return response


def _inverse_steps(log_g: torch.Tensor) -> torch.Tensor:
    """``raw`` with ``monotone_log_response(raw)`` = ``log_g`` (steps below :data:`MIN_STEP` raised to it)."""
    steps = log_g.double().diff(dim=0).clamp_min(MIN_STEP)
    return steps + torch.log(-torch.expm1(-steps))  # softplus^-1


class HDRMerge(nn.Module):
    """Radiance merge of an exposure stack with a fixed or a learnable camera response.

    Args:
        response: ``(256, 3)`` camera response (radiance per level, > 0; for ``"robertson"`` level 0
            may be 0), e.g. from :func:`~mestereo.hdr.calibrate_debevec`; ``None``: OpenCV's default
            for ``method``.
        method: ``"debevec"`` (:func:`merge_debevec`) or ``"robertson"`` (:func:`merge_robertson`).
        learnable: the log response becomes an ``nn.Parameter``, increasing by construction
            (:func:`monotone_log_response`: softplus steps between levels, ``g(128)`` kept at the
            initial response's). It starts at ``response``, with any step below 1e-4 raised to 1e-4,
            so a fixed and a learnable module built from an increasing response agree. A level 0 of 0
            (Robertson's default ``z / 128``) has no finite log: it starts at half of level 1's
            radiance, inside the range level 0 stands for; Robertson gives level 0 no weight, so at
            8-bit levels the merge is unchanged.

    Shape:
        - stack: ``(B, N, 3, H, W)`` in [0, 1]; times ``(N,)`` or ``(B, N)`` seconds.
        - output: ``(B, 3, H, W)`` linear radiance.

    Example:
        >>> merge = HDRMerge(learnable=True)
        >>> stack = torch.rand(1, 3, 3, 8, 10)
        >>> merge(stack, torch.tensor([0.25, 1.0, 4.0])).shape
        torch.Size([1, 3, 8, 10])
    """

    def __init__(self, response: torch.Tensor | None = None, method: str = "debevec", learnable: bool = False) -> None:
        super().__init__()
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.learnable = bool(learnable)
        if response is None:
            response = default_response(method)
        else:
            response = check_response(response, zero_black=method == "robertson").detach()
        if self.learnable:
            log_g = _black_stand_in(response).double().log()
            self.raw = nn.Parameter(_inverse_steps(log_g).float())
            self.register_buffer("anchor", log_g[MIDDLE].float())
        else:
            self.register_buffer("response", response.float().clone())

    def log_response(self) -> torch.Tensor:
        """The ``(256, 3)`` log response in use."""
        if self.learnable:
            return monotone_log_response(self.raw, self.anchor)
        return self.response.log()

    def forward(self, stack: torch.Tensor, times) -> torch.Tensor:
        stack = _check_stack(stack)
        times = check_times(times, stack.shape[1], stack.shape[0], stack, "times")[:, :, None, None, None]
        if self.learnable:
            log_g = self.log_response().to(stack.dtype)
            response = log_g.exp()
        else:
            response = self.response.to(device=stack.device, dtype=stack.dtype)
            log_g = response.log()
        if self.method == "debevec":
            return _debevec(stack, times.log(), log_g)
        return _robertson(stack, times, response)

    def extra_repr(self) -> str:
        return f"method={self.method!r}, learnable={self.learnable}"
