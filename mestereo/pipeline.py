"""One shape for every method: a per-exposure stereo backend followed by a disparity fusion."""

from __future__ import annotations

import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_shape, check_tensor


def check_stack(stack: torch.Tensor, name: str = "stack") -> None:
    """A multi-exposure stereo stack: ``(B, N, 2, 3, H, W)`` float in [0, 1]."""
    check_tensor(stack, name)
    check_shape(stack, name, "B,N,2,3,H,W")
    check_float(stack, name)
    check_range(stack, name)


class StereoFusionPipeline(nn.Module):
    """Stack ``(B, N, 2, 3, H, W)`` -> fused disparity ``(B, 1, H, W)``.

    The N exposures run as one batch through ``backend`` (any module mapping a stereo pair
    ``(B, 2, 3, H, W)`` to a disparity ``(B, 1, H, W)``), then ``fusion`` (a
    :class:`~mestereo.DisparityFusion`) blends the N disparity maps, weighted on the left images.

    Args:
        backend: per-exposure stereo matcher.
        fusion: disparity fusion with ``weights(disparities, images)`` and ``blend(disparities, weights)``.

    Example:
        >>> from mestereo import DisparityFusion
        >>> class Flat(torch.nn.Module):
        ...     def forward(self, pair):
        ...         return pair.new_full((pair.shape[0], 1, *pair.shape[-2:]), 4.0)
        >>> pipe = StereoFusionPipeline(Flat(), DisparityFusion())
        >>> pipe(torch.rand(1, 3, 2, 3, 16, 20)).shape
        torch.Size([1, 1, 16, 20])
    """

    def __init__(self, backend: nn.Module, fusion: nn.Module) -> None:
        super().__init__()
        if not isinstance(backend, nn.Module):
            raise TypeError(f"backend must be an nn.Module mapping a pair (B, 2, 3, H, W) to a disparity "
                            f"(B, 1, H, W), got {type(backend).__name__}")
        methods = all(callable(getattr(fusion, m, None)) for m in ("weights", "blend"))
        if not isinstance(fusion, nn.Module) or not methods:
            raise TypeError(f"fusion must be an nn.Module with weights() and blend() (e.g. DisparityFusion), "
                            f"got {type(fusion).__name__}")
        self.backend = backend
        self.fusion = fusion

    def per_exposure(self, stack: torch.Tensor) -> torch.Tensor:
        """Disparity of every exposure: ``(B, N, 2, 3, H, W)`` -> ``(B, N, 1, H, W)``."""
        check_stack(stack)
        b, n = stack.shape[:2]
        disparities = self.backend(stack.flatten(0, 1))
        return disparities.unflatten(0, (b, n))

    def per_exposure_right(self, stack: torch.Tensor) -> torch.Tensor:
        """Right-view disparities ``(B, N, 1, H, W)``: the backend run on the mirrored, swapped pair.

        Mirroring both views and swapping them turns the right view into a left reference whose
        matches lie at positive disparities; the result is mirrored back. Any backend works. A backend
        that names a cheaper matcher for its right view (a ``right_matcher`` submodule, e.g.
        ``pretrained_du2cnn(right_view="sgbm")``) has that matcher run on the mirrored pair instead.
        """
        check_stack(stack)
        b, n = stack.shape[:2]
        mirrored = stack.flatten(0, 1).flip(-1)[:, [1, 0]]
        matcher = getattr(self.backend, "right_matcher", None)
        matcher = self.backend if matcher is None else matcher
        return matcher(mirrored).flip(-1).unflatten(0, (b, n))

    def forward(
        self, stack: torch.Tensor, return_intermediates: bool = False
    ) -> torch.Tensor | dict[str, torch.Tensor]:
        sequence = None
        if return_intermediates and self.training and hasattr(self.backend, "sequence"):
            # a backend that refines iteratively: every estimate, for deep supervision
            check_stack(stack)
            estimates = self.backend.sequence(stack.flatten(0, 1))
            disparities = estimates[-1].unflatten(0, stack.shape[:2])
            sequence = torch.stack(estimates[:-1]).unflatten(1, stack.shape[:2]) if len(estimates) > 1 else None
        else:
            disparities = self.per_exposure(stack)
        right = self.per_exposure_right(stack) if getattr(self.fusion, "needs_right", False) else None
        left = stack[:, :, 0]
        # a fusion without left-right consistency is called with the two arguments every fusion takes
        extra = () if right is None else (right,)
        weights = self.fusion.weights(disparities, left, *extra)
        fused = self.fusion.blend(disparities, weights)
        if not return_intermediates:
            return fused
        out = {"disparity": fused, "disparities": disparities, "weights": weights}
        if sequence is not None:
            out["sequence"] = sequence
        if right is not None:
            out["disparities_right"] = right
        return out
