"""StereoFusionPipeline's right views: the backend on the mirrored pairs, or the matcher the backend names for them."""

import torch
from torch import nn

from mestereo import DisparityFusion, StereoFusionPipeline


class Constant(nn.Module):
    """A backend giving ``value`` everywhere, counting the pairs it saw."""

    def __init__(self, value: float) -> None:
        super().__init__()
        self.value, self.pairs = value, 0

    def forward(self, pair: torch.Tensor) -> torch.Tensor:
        self.pairs += pair.shape[0]
        return pair.new_full((pair.shape[0], 1, *pair.shape[-2:]), self.value)


def test_the_right_views_come_from_the_backends_right_matcher_when_it_names_one():
    stack = torch.rand(2, 3, 2, 3, 8, 12)
    backend = Constant(5.0)
    plain = StereoFusionPipeline(backend, DisparityFusion())
    assert torch.equal(plain.per_exposure_right(stack), torch.full((2, 3, 1, 8, 12), 5.0)) and backend.pairs == 6
    backend.right_matcher = Constant(7.0)
    named = StereoFusionPipeline(backend, DisparityFusion(consistency=1.0))
    out = named(stack, return_intermediates=True)
    assert torch.equal(out["disparities"], torch.full((2, 3, 1, 8, 12), 5.0))
    assert torch.equal(out["disparities_right"], torch.full((2, 3, 1, 8, 12), 7.0))
    assert backend.pairs == 12 and backend.right_matcher.pairs == 6  # the mirrored pairs went to the matcher only
