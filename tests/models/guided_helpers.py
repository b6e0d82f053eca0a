"""A tiny guided Du2CNN and the checks its inference-only options share (trust_hints, holes)."""

from __future__ import annotations

import torch
from test_matching_head import TINY_ENCODER, TINY_MATCHING

from mestereo.models import Du2CNN


def tiny_guided(**kwargs) -> Du2CNN:
    """An untrained guided network small enough for a test, the same weights for the same seed."""
    torch.manual_seed(0)
    return Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, decoder={"channels": 32, "min_channels": 4},
                  matching=TINY_MATCHING, guidance={"sgbm": {"num_disparities": 16}}, **kwargs)


def shifted_pair(texture: torch.Tensor, shift: int = 8) -> torch.Tensor:
    """A pair ``(1, 2, 3, H, W - shift)`` whose right view sees ``texture`` ``shift`` px to the left."""
    return torch.stack([texture[..., shift:], texture[..., :-shift]], dim=1)


def assert_training_sees_the_networks_own_output(option: Du2CNN, plain: Du2CNN, pair: torch.Tensor) -> None:
    """In training mode, a network with an inference-only option gives what the plain one gives."""
    option.train()
    plain.train()
    with torch.no_grad():
        torch.manual_seed(2)
        a = option.sequence(pair)[-1]
        torch.manual_seed(2)
        b = plain.sequence(pair)[-1]
    torch.testing.assert_close(a, b)
