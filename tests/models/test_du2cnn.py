"""Du2CNN: any size in, same size out; checks; gradients through both encoders, decoder and mono net."""

import pytest
import torch

from mestereo.models import Du2CNN


def test_odd_size_pair_gives_a_finite_non_negative_map_of_that_size(make_du2cnn):
    net = make_du2cnn().eval()
    with torch.no_grad():
        out = net(torch.rand(3, 2, 3, 123, 187))
    assert out.shape == (3, 1, 123, 187)
    assert torch.isfinite(out).all() and (out >= 0).all()


@pytest.mark.parametrize("size", [(1, 1), (7, 5), (32, 64)])
def test_tiny_and_exact_sizes(make_du2cnn, size):
    net = make_du2cnn().eval()
    with torch.no_grad():
        assert net(torch.rand(1, 2, 3, *size)).shape == (1, 1, *size)


def test_disparity_is_predicted_relative_to_the_width(make_du2cnn):
    # A constant relative prediction p becomes p * W pixels: the same model serves any resolution.
    net = make_du2cnn().eval()
    with torch.no_grad():
        net.decoder.head.weight.zero_()
        for w in (40, 80, 161):
            torch.testing.assert_close(net(torch.rand(1, 2, 3, 24, w)), torch.full((1, 1, 24, w), 0.05 * w))


def test_disparity_scale_makes_the_output_pixels_at_any_width(make_du2cnn):
    # With disparity_scale the same constant prediction is the same number of pixels at every width.
    net = make_du2cnn()
    net.disparity_scale = 32.0
    net.eval()
    with torch.no_grad():
        net.decoder.head.weight.zero_()
        for w in (40, 80, 161):
            torch.testing.assert_close(net(torch.rand(1, 2, 3, 24, w)), torch.full((1, 1, 24, w), 0.05 * 32.0))


def test_dtype_and_device_are_preserved(make_du2cnn):
    net = make_du2cnn().double().eval()
    with torch.no_grad():
        out = net(torch.rand(1, 2, 3, 33, 47, dtype=torch.float64))
    assert out.dtype == torch.float64 and out.device.type == "cpu"


@pytest.mark.parametrize("encoder_input, channels", [("clues", 1), ("rgb", 3), ("rgb_clues", 4)])
def test_encoder_inputs(make_du2cnn, encoder_input, channels):
    net = make_du2cnn(encoder_input=encoder_input).eval()
    assert net.encoder.left.stem[0].in_channels == channels
    assert (net.mono is None) == (encoder_input == "rgb")
    views = torch.rand(4, 3, 32, 32)
    with torch.no_grad():
        inputs = net.encoder_inputs(views)
        assert inputs.shape == (4, channels, 32, 32)
        if "clues" in encoder_input:  # each pair's clues standardised jointly over both views
            clues = inputs[:, -1:].unflatten(0, (2, 2))
            torch.testing.assert_close(clues.mean(dim=(0, 2, 3, 4)), torch.zeros(2), atol=1e-5, rtol=0)
            torch.testing.assert_close(clues.std(dim=(0, 2, 3, 4)), torch.ones(2), atol=1e-3, rtol=0)
        assert net(torch.rand(1, 2, 3, 20, 30)).shape == (1, 1, 20, 30)


def test_mono_scale_feeds_the_clue_network_a_smaller_image(make_du2cnn):
    net = make_du2cnn().eval()
    net.mono_scale = 0.5
    seen = []
    net.mono.register_forward_hook(lambda module, args, out: seen.append((args[0].shape, out.shape)))
    with torch.no_grad():
        assert net(torch.rand(1, 2, 3, 50, 70)).shape == (1, 1, 50, 70)
    assert seen == [(torch.Size([2, 3, 32, 48]), torch.Size([2, 1, 32, 48]))]  # half of the padded 64 x 96
    with pytest.raises(ValueError, match="mono_scale"):
        Du2CNN(mono_scale=0.0)


def _grad_norms(module):
    return [p.grad.abs().sum().item() if p.grad is not None else 0.0 for p in module.parameters()]


def test_backward_reaches_both_encoders_the_decoder_and_the_mono_net(make_du2cnn):
    net = make_du2cnn().train()
    pair = torch.rand(2, 2, 3, 64, 64, requires_grad=True)
    net(pair).mean().backward()
    for part in (net.encoder.left, net.encoder.right, net.decoder, net.mono.pretrained):
        assert sum(_grad_norms(part)) > 0
    assert pair.grad[:, 0].abs().sum() > 0 and pair.grad[:, 1].abs().sum() > 0  # both views matter


def test_frozen_mono_net_gets_no_gradients(make_du2cnn):
    net = make_du2cnn(freeze=True).train()
    net(torch.rand(2, 2, 3, 64, 64)).mean().backward()
    assert all(p.grad is None for p in net.mono.parameters())
    assert sum(_grad_norms(net.encoder.left)) > 0 and sum(_grad_norms(net.encoder.right)) > 0


def test_encoders_differ_after_init_and_after_a_step(make_du2cnn):
    net = make_du2cnn().train()
    left, right = net.encoder.left.state_dict(), net.encoder.right.state_dict()

    def differ():
        return any(not torch.equal(a, b) for a, b in zip(net.encoder.left.parameters(),
                                                          net.encoder.right.parameters(), strict=True))

    assert differ() and left.keys() == right.keys()
    optimizer = torch.optim.SGD(net.parameters(), lr=0.1)
    net(torch.rand(1, 2, 3, 64, 64)).mean().backward()
    before = [p.clone() for p in net.encoder.left.parameters()]
    optimizer.step()
    assert differ()
    assert any(not torch.equal(a, b) for a, b in zip(before, net.encoder.left.parameters(), strict=True))


def test_shared_weights_are_one_set(make_du2cnn):
    net = make_du2cnn(shared_weights=True)
    assert net.encoder.left is net.encoder.right
    assert not any(k.startswith("encoder.encoders.1.") for k in net.state_dict())
    net(torch.rand(1, 2, 3, 64, 64)).mean().backward()
    assert sum(_grad_norms(net.encoder.left)) > 0


@pytest.mark.parametrize("correlation", [False, True])
def test_gradcheck_float64(make_du2cnn, correlation):
    net = make_du2cnn(correlation=correlation).double().eval()
    pair = (0.1 + 0.8 * torch.rand(1, 2, 3, 20, 24, dtype=torch.float64)).requires_grad_()
    assert torch.autograd.gradcheck(net, (pair,), fast_mode=True)


@pytest.mark.parametrize(
    "pair, error, message",
    [
        (torch.rand(2, 3, 32, 32), ValueError, r"pair must have shape \(B,V,C,H,W\)"),
        (torch.rand(1, 1, 3, 32, 32), ValueError, r"V\s*=\s*2"),
        (torch.rand(1, 3, 3, 32, 32), ValueError, r"V\s*=\s*2"),
        (torch.rand(1, 2, 1, 32, 32), ValueError, r"C\s*=\s*3"),
        (torch.rand(1, 2, 3, 32, 32) + 1.0, ValueError, r"finite values in \[0.0, 1.0\]"),
        (torch.full((1, 2, 3, 8, 8), float("nan")), ValueError, "finite values"),
        (torch.zeros(1, 2, 3, 8, 8, dtype=torch.uint8), TypeError, "floating-point"),
        ([[0.5]], TypeError, "must be a torch.Tensor"),
    ],
)
def test_bad_input_raises_a_clear_error(make_du2cnn, pair, error, message):
    with pytest.raises(error, match=message):
        make_du2cnn()(pair)


def test_bad_configuration_raises():
    with pytest.raises(ValueError, match="encoder_input must be one of"):
        Du2CNN(encoder_input="depth")
    with pytest.raises(TypeError, match="unexpected keyword"):
        Du2CNN(encoder={"width": 3})
    with pytest.raises(ValueError, match="disparity_scale must be a positive"):
        Du2CNN(disparity_scale=0.0)
