"""Small network configurations shared by the model tests (CPU-cheap, the same code paths as the real ones)."""

import pytest

from mestereo.models import Du2CNN, MonoDepthClues

TINY_ENCODER = {
    "stem_channels": 8,
    "widths": [8, 16, 16, 24, 32],
    "depths": [1, 1, 1, 1, 1],
    "kernels": [3, 3, 5, 3, 3],
    "strides": [1, 2, 2, 2, 2],
    "expansions": [1, 2, 2, 2, 2],
    "fused": [True, False, False, False, False],
}
TINY_DECODER = {"channels": 32, "min_channels": 4}


def _tiny_mono(**kwargs) -> MonoDepthClues:
    return MonoDepthClues(**({"variant": "resnet18", "width": 8, "features": 8, "head_channels": 4} | kwargs))


def _tiny_du2cnn(encoder_input: str = "clues", shared_weights: bool = False, freeze: bool = False,
                 correlation: bool = False, cost_head: bool = False, disparity_scale: float = 16.0) -> Du2CNN:
    matching = {"correlation_levels": [1, 2], "max_disparity": 16} if correlation or cost_head else {}
    return Du2CNN(
        _tiny_mono(freeze=freeze),
        encoder_input=encoder_input,
        encoder=TINY_ENCODER | {"shared_weights": shared_weights} | matching,
        decoder=TINY_DECODER,
        disparity_scale=disparity_scale if matching else None,
        cost_head={"level": 1, "channels": 8, "layers": 1} if cost_head else None,
    )


@pytest.fixture
def make_mono():
    """``make_mono(**MonoDepthClues kwargs)``: a narrow ResNet-18 depth-clue network."""
    return _tiny_mono


@pytest.fixture
def make_du2cnn():
    """``make_du2cnn(encoder_input=..., shared_weights=..., freeze=..., correlation=..., cost_head=...,
    disparity_scale=...)``: a narrow Du2CNN (``correlation=True``: cost volumes at 1/4 and 1/8, disparities in
    pixels; ``cost_head=True`` also refines the 1/4 volume's soft arg-max, as the compact config)."""
    return _tiny_du2cnn


@pytest.fixture
def tiny_encoder_kwargs():
    return dict(TINY_ENCODER)

