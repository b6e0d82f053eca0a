"""trust_hints: where a valid hint and the guided network disagree by more than the tolerance, the hint wins;
elsewhere (agreement, no hint, training) the network's value stays."""

import pytest
import torch
from guided_helpers import assert_training_sees_the_networks_own_output, shifted_pair, tiny_guided
from test_matching_head import TINY_ENCODER, TINY_MATCHING

from mestereo.models import Du2CNN
from mestereo.models.guidance import trust_hints

NAN = float("nan")


def test_by_hand_the_tolerance_is_exclusive_and_missing_hints_keep_the_network():
    d = torch.tensor([10.0, 10.0, 10.0, 10.0, 10.0]).view(1, 1, 1, 5)
    h = torch.tensor([13.0, 13.5, 6.0, NAN, 10.2]).view(1, 1, 1, 5)
    out = trust_hints(d, h, 3.0)
    assert out.flatten().tolist() == [10.0, 13.5, 6.0, 10.0, 10.0]
    assert trust_hints(d, h, 0.0).flatten().tolist() == [13.0, 13.5, 6.0, 10.0, pytest.approx(10.2)]


def test_infinite_hints_count_as_none_and_a_narrow_output_takes_the_hint_at_full_precision():
    d = torch.full((1, 1, 1, 3), 10.0)
    h = torch.tensor([float("inf"), -float("inf"), 90.37]).view(1, 1, 1, 3)
    assert trust_hints(d, h, 2.0).flatten().tolist() == [10.0, 10.0, pytest.approx(90.37)]
    out = trust_hints(d.to(torch.bfloat16), h, 2.0)
    assert out.dtype == torch.float32 and out.flatten()[2].item() == h.flatten()[2].item()


def test_gradient_flows_to_the_network_where_it_is_kept_and_gradcheck_float64():
    d = torch.tensor([[[[1.0, 5.0, 9.0]]]], dtype=torch.float64, requires_grad=True)
    h = torch.tensor([[[[1.5, NAN, 2.0]]]], dtype=torch.float64)
    trust_hints(d, h, 3.0).sum().backward()
    assert d.grad.flatten().tolist() == [1.0, 1.0, 0.0]  # the last pixel took the hint
    assert torch.autograd.gradcheck(lambda x: trust_hints(x, h, 3.0), (d.detach().requires_grad_(),))


@pytest.mark.parametrize(("hints", "tolerance", "words"), [
    (torch.zeros(1, 1, 4, 4), 3.0, "must have the shape of disparity"),
    (torch.zeros(1, 1, 4, 5), -1.0, "tolerance must be a number of pixels >= 0"),
    (torch.zeros(1, 1, 4, 5), True, "tolerance must be a number of pixels, got bool"),
    (torch.zeros(1, 1, 4, 5, dtype=torch.int64), 3.0, "hints"),
])
def test_bad_arguments_are_clear_errors(hints, tolerance, words):
    with pytest.raises((ValueError, TypeError), match=words):
        trust_hints(torch.zeros(1, 1, 4, 5), hints, tolerance)


def test_the_network_takes_the_hints_where_it_disagrees_at_inference_only():
    pytest.importorskip("cv2")
    plain, trusting = tiny_guided().eval(), tiny_guided(trust_hints=0.0).eval()
    trusting.load_state_dict(plain.state_dict())
    texture = torch.rand(1, 3, 40, 72, generator=torch.Generator().manual_seed(1))
    pair = shifted_pair(texture)  # the right view 8 px to the left
    with torch.no_grad():
        hints = plain._hints(pair)
        own, out = plain(pair), trusting(pair)
    valid = hints.isfinite()
    assert valid.float().mean() > 0.3  # the matcher finds the shift on most of the texture
    torch.testing.assert_close(out[valid], hints[valid])
    torch.testing.assert_close(out[~valid], own[~valid])
    assert not torch.allclose(own[valid], hints[valid], atol=0.5)  # an untrained network: the hints changed it
    assert_training_sees_the_networks_own_output(trusting, plain, pair)


def test_the_option_is_checked():
    with pytest.raises(ValueError, match="trust_hints must be a number of pixels >= 0"):
        tiny_guided(trust_hints=-2.0)
    with pytest.raises(TypeError, match="trust_hints must be a number of pixels, got str"):
        tiny_guided(trust_hints="2")
    with pytest.raises(ValueError, match="trust_hints needs guidance"):
        Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, matching=TINY_MATCHING, trust_hints=3.0)
