"""soft_argmax / CostVolumeHead, the decoder's refinement of a coarse disparity, and their place in Du2CNN."""

import pytest
import torch
import torch.nn.functional as F

from mestereo.models import Decoder, Du2CNN
from mestereo.models.correlation import correlation_1d
from mestereo.models.cost_head import CostVolumeHead, soft_argmax
from mestereo.models.cost_volume import CostVolume


def test_soft_argmax_by_hand():
    logits = torch.log(torch.tensor([0.1, 0.2, 0.3, 0.4])).view(1, 4, 1, 1)
    assert soft_argmax(logits).item() == pytest.approx(0 * 0.1 + 1 * 0.2 + 2 * 0.3 + 3 * 0.4)
    torch.testing.assert_close(soft_argmax(torch.zeros(2, 7, 3, 5)), torch.full((2, 1, 3, 5), 3.0))  # flat: the middle


def test_soft_argmax_gradcheck_float64():
    logits = torch.randn(1, 5, 2, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(soft_argmax, (logits,))


def test_head_starts_from_the_raw_correlation_and_finds_a_clean_shift():
    g = torch.Generator().manual_seed(0)
    right = F.normalize(torch.randn(1, 32, 6, 40, generator=g), dim=1)
    left = torch.roll(right, 3, dims=-1)
    cost = correlation_1d(left, right, 8) * 32 * 40  # unit vectors: a sharp, well-separated peak
    head = CostVolumeHead(8).eval()
    with torch.no_grad():
        # candidates 4 input pixels apart: the 3-step shift is 12 px
        out = head(CostVolume(cost, spacing=4.0, level=1))
        torch.testing.assert_close(out, soft_argmax(cost) * 4)
        assert torch.allclose(out[..., 8:], torch.tensor(12.0), atol=4e-3)


def test_head_gradcheck_float64():
    head = CostVolumeHead(6, channels=4, layers=1).double().eval()
    torch.nn.init.normal_(head.scores.weight, std=0.1)  # away from the zero initialisation
    cost = torch.randn(1, 6, 4, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda c: head(CostVolume(c, spacing=2.0, level=0)), (cost,))


def test_head_bad_input():
    with pytest.raises(ValueError, match=r"cost must have shape \(B, 6, H, W\)"):
        CostVolumeHead(6)(CostVolume(torch.rand(1, 5, 4, 4), spacing=4.0, level=1))
    with pytest.raises(TypeError, match="volume must be a CostVolume"):
        CostVolumeHead(6)(torch.rand(1, 6, 4, 4))  # bare scores: their spacing unknown
    with pytest.raises(ValueError, match="candidates >= 1"):
        CostVolumeHead(0)


def test_decoder_adds_the_resized_offset_before_the_softplus():
    dec = Decoder([8, 16], channels=16).eval()
    with torch.no_grad():
        dec.head.weight.zero_()
        dec.head.bias.zero_()
        feats = [torch.rand(1, 8, 8, 12), torch.rand(1, 16, 4, 6)]
        offset = torch.randn(1, 1, 2, 3) * 4  # any size: resized bilinearly to the head's
        expected = F.softplus(F.interpolate(offset, size=(16, 24), mode="bilinear", align_corners=False))
        torch.testing.assert_close(dec(feats, offset), expected)


@pytest.mark.parametrize("disparity_scale", [1.0, 16.0])
def test_du2cnn_refines_the_cost_volumes_disparity(make_du2cnn, disparity_scale):
    net = make_du2cnn(cost_head=True, disparity_scale=disparity_scale).eval()
    pair = torch.rand(1, 2, 3, 37, 70)  # padded to 64 x 96 inside, cropped back
    with torch.no_grad():
        torch.nn.init.normal_(net.cost_head.scores.weight, std=0.2)  # a head that does something
        net.decoder.head.weight.zero_()
        net.decoder.head.bias.zero_()
        out = net(pair)
        padded = F.pad(pair.flatten(0, 1), (0, 96 - 70, 0, 64 - 37), mode="replicate").unflatten(0, (1, 2))
        left, right = net.encoder_inputs(padded.transpose(0, 1).flatten(0, 1)).chunk(2)
        quarter_l, quarter_r = net.encoder.left(left)[1], net.encoder.right(right)[1]
        cost = correlation_1d(quarter_l, quarter_r, 4)  # 16 px at 1/4: 4 candidates, 4 px a step
        coarse_px = net.cost_head.read(net.cost_head.logits(cost)) * 4
        units = F.interpolate(coarse_px / disparity_scale, size=(64, 96), mode="bilinear", align_corners=False)
        expected = F.softplus(units)[..., :37, :70] * disparity_scale
    torch.testing.assert_close(out, expected)


def test_cost_head_needs_a_correlation_at_its_level(tiny_encoder_kwargs):
    tiny = tiny_encoder_kwargs
    with pytest.raises(ValueError, match="cost_head level 2 has no correlation"):
        Du2CNN(encoder_input="rgb", encoder=tiny | {"correlation_levels": [1]}, cost_head={"level": 2},
               disparity_scale=1.0)
    with pytest.raises(ValueError, match="cost_head needs disparity_scale"):
        Du2CNN(encoder_input="rgb", encoder=tiny | {"correlation_levels": [1]}, cost_head={"level": 1})
    net = Du2CNN(encoder_input="rgb", encoder=tiny | {"correlation_levels": [1], "max_disparity": 32},
                 cost_head={"level": 1, "channels": 8, "layers": 1}, disparity_scale=1.0, decoder={"channels": 32})
    assert net.cost_head.candidates == 8 and not net.decoder.head.bias.detach().any()
