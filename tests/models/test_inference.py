"""Inference transforms (BatchNorm folding, channels-last weights, bfloat16 autocast) and the no-autograd fast
paths of the matching network: each equal to the plain model within float tolerance."""

import pytest
import torch
from torch import nn

from mestereo.models import Du2CNN
from mestereo.models.inference import Autocast, cpu_has_bf16, fold_batch_norms, fold_conv_bn, optimize_for_inference
from mestereo.models.mbconv import ConvBNAct, FusedMBConv, MBConv
from mestereo.models.resnet import BasicBlock, Bottleneck

TINY_ENCODER = {"stem_channels": 8, "widths": [8, 16, 16, 24, 32], "depths": [1, 1, 1, 1, 1],
                "kernels": [3, 3, 3, 3, 3], "strides": [1, 2, 2, 2, 2], "expansions": [1, 2, 2, 2, 2],
                "fused": [True, True, False, False, False], "shared_weights": True}
TINY_MATCHING = {"max_disparity": 16, "refinement": {"iterations": 2, "radius": 2}, "fine": {"channels": 8}}


def randomize(net: nn.Module, seed: int = 0) -> nn.Module:
    """Every parameter and BatchNorm statistic drawn at random (the zero-initialised heads of a fresh network
    would hide a wrong refinement or upsampling path), in eval mode."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_((torch.rand(p.shape, generator=g) - 0.5) * 0.6)
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.running_mean.copy_(torch.randn(m.num_features, generator=g) * 0.2)
                m.running_var.copy_(torch.rand(m.num_features, generator=g) * 1.5 + 0.5)
                m.weight.add_(1.0)
    return net.eval()


def plain(net: nn.Module, *inputs: torch.Tensor) -> torch.Tensor:
    """The reference: ``net`` with autograd on (its parameters need gradients), which takes the plain routes
    (BatchNorm after the convolution, the direct correlation sums, bilinear warps, the softmax of the mask)."""
    with torch.enable_grad():
        return net(*inputs).detach()


def _sharp() -> Du2CNN:
    return Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, decoder={"channels": 32, "min_channels": 4},
                  matching=TINY_MATCHING)


def test_fold_conv_bn_equals_conv_then_batchnorm():
    g = torch.Generator().manual_seed(0)
    for conv in (nn.Conv2d(4, 6, 3, padding=1, bias=False), nn.Conv2d(4, 6, 1, stride=2, bias=True),
                 nn.Conv2d(6, 6, 3, groups=6, padding=1, bias=False)):
        bn = randomize(nn.BatchNorm2d(6), 1)
        weight, bias = fold_conv_bn(conv, bn)
        x = torch.randn(2, conv.in_channels, 9, 11, generator=g)
        got = nn.functional.conv2d(x, weight, bias, conv.stride, conv.padding, conv.dilation, conv.groups)
        torch.testing.assert_close(got, bn(conv(x)), atol=1e-5, rtol=1e-5)


def test_fold_conv_bn_by_hand():
    conv = nn.Conv2d(1, 1, 1, bias=False)
    bn = nn.BatchNorm2d(1, eps=0.0).eval()
    with torch.no_grad():
        conv.weight.fill_(2.0)
        bn.running_mean.fill_(1.0)
        bn.running_var.fill_(4.0)
        bn.weight.fill_(3.0)
        bn.bias.fill_(0.5)
    weight, bias = fold_conv_bn(conv, bn)
    # 3 * (2x - 1) / 2 + 0.5 = 3x - 1
    assert weight.flatten().tolist() == [3.0] and bias.tolist() == [-1.0]


@pytest.mark.parametrize("make", [lambda: ConvBNAct(5, 8, 3, stride=2), lambda: MBConv(8, 8, 3, 1, 2),
                                  lambda: FusedMBConv(8, 12, 3, 2, 2, 0.25), lambda: BasicBlock(8, 8),
                                  lambda: Bottleneck(16, 4)],
                         ids=["conv_bn_act", "mbconv", "fused_mbconv", "basic_block", "bottleneck"])
def test_folded_block_equals_the_unfolded_one(make):
    block = randomize(make(), 2)
    x = torch.randn(2, next(m for m in block.modules() if isinstance(m, nn.Conv2d)).in_channels, 10, 12,
                    generator=torch.Generator().manual_seed(3))
    want = plain(block, x)
    with torch.no_grad():
        on_the_fly = block(x)  # inference folds on the fly, the parameters stay
        folded = fold_batch_norms(block)
        got = folded(x)
    torch.testing.assert_close(on_the_fly, want, atol=1e-5, rtol=1e-5)
    assert not any(isinstance(m, nn.BatchNorm2d) for m in folded.modules())
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)


def test_folding_refuses_a_model_in_training_mode():
    with pytest.raises(ValueError, match="eval mode"):
        fold_batch_norms(ConvBNAct(3, 4, 3).train())


def test_optimized_matching_network_equals_the_plain_one_and_leaves_it_untouched():
    net = randomize(_sharp(), 4)
    state = {k: v.clone() for k, v in net.state_dict().items()}
    pair = torch.rand(2, 2, 3, 37, 70, generator=torch.Generator().manual_seed(5))
    want = plain(net, pair)
    with torch.inference_mode():
        fast = optimize_for_inference(net)
        got = fast(pair)
    assert fast is not net and not any(isinstance(m, nn.BatchNorm2d) for m in fast.modules())
    assert all(p.is_contiguous(memory_format=torch.channels_last) for p in fast.parameters() if p.ndim == 4)
    assert net.state_dict().keys() == state.keys()
    assert all(torch.equal(v, state[k]) for k, v in net.state_dict().items())
    torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-5)


def test_optimized_compact_network_with_depth_clues_equals_the_plain_one(make_du2cnn):
    net = randomize(make_du2cnn("rgb_clues", correlation=True, cost_head=True), 6)
    pair = torch.rand(1, 2, 3, 40, 64, generator=torch.Generator().manual_seed(7))
    want = plain(net, pair)
    with torch.inference_mode():
        got = optimize_for_inference(net)(pair)
    torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-4)


def test_inference_paths_equal_the_autograd_paths_of_the_matching_network():
    """In inference the correlation, the warped-feature cost and the convex upsampling take faster routes
    than with autograd; both routes give the same disparities."""
    net = randomize(_sharp(), 8)
    pair = torch.rand(2, 2, 3, 40, 72, generator=torch.Generator().manual_seed(9))
    reference = plain(net, pair)
    with torch.inference_mode():
        fast = net(pair)
    torch.testing.assert_close(fast, reference, atol=1e-4, rtol=1e-5)


def test_autocast_wrapper_gives_float32_close_to_float32_and_reaches_the_network():
    net = randomize(_sharp(), 10)
    wrapped = optimize_for_inference(net, bf16=True)
    assert isinstance(wrapped, Autocast)
    assert wrapped.matching is wrapped.net.matching and wrapped.hints == net.hints
    pair = torch.rand(1, 2, 3, 32, 64, generator=torch.Generator().manual_seed(11))
    with torch.inference_mode():
        want, got = net(pair), wrapped(pair)
        steps = wrapped.sequence(pair)
    assert got.dtype == torch.float32 and all(s.dtype == torch.float32 for s in steps)
    # bfloat16 keeps 8 significant bits: close, not equal
    assert float((got - want).abs().mean()) < 0.05 * float(want.abs().mean()) + 0.05


def test_bf16_auto_follows_the_cpu(monkeypatch):
    import mestereo.models.inference as inference

    block = ConvBNAct(3, 4, 3).eval()
    monkeypatch.setattr(inference, "cpu_has_bf16", lambda: False)
    assert not isinstance(optimize_for_inference(block, bf16="auto"), Autocast)
    monkeypatch.setattr(inference, "cpu_has_bf16", lambda: True)
    assert isinstance(optimize_for_inference(block, bf16="auto"), Autocast)
    assert isinstance(cpu_has_bf16(), bool)
    with pytest.raises(ValueError, match="bf16"):
        optimize_for_inference(block, bf16="yes")


def test_pretrained_builder_optimize_key_gives_the_same_disparities():
    from mestereo.models.pretrained import pretrained_du2cnn

    pair = torch.rand(1, 2, 3, 48, 64, generator=torch.Generator().manual_seed(12))
    with torch.inference_mode():
        plain = pretrained_du2cnn(scale=0.67)(pair)
        fast = pretrained_du2cnn(scale=0.67, optimize=True)(pair)
    torch.testing.assert_close(fast, plain, atol=1e-4, rtol=1e-5)


@pytest.mark.parametrize("backend", ["du2cnn", "du2cnn_guided"])
def test_the_apps_backends_run_the_inference_options_of_their_config(backend):
    pytest.importorskip("cv2")
    from hydra.utils import instantiate

    from mestereo.config import compose

    cfg = compose([f"backend={backend}"])
    assert cfg.backend.optimize.bf16 is False  # bfloat16 moves the disparities: off by default
    fast = instantiate(cfg.backend)
    plain = instantiate(compose([f"backend={backend}", "backend.optimize=false"]).backend)
    weights = [p for p in fast.parameters() if p.ndim == 4]
    assert weights and all(p.is_contiguous(memory_format=torch.channels_last) for p in weights)
    assert not isinstance(fast, Autocast)
    pair = torch.rand(1, 2, 3, 40, 72, generator=torch.Generator().manual_seed(13))
    with torch.inference_mode():
        torch.testing.assert_close(fast(pair), plain(pair), atol=1e-4, rtol=1e-5)


def test_inference_in_place_steps_leave_the_inputs_alone():
    g = torch.Generator().manual_seed(14)
    for block in (MBConv(8, 8, 3, 1, 2), FusedMBConv(8, 8, 3, 1, 1, 0.25), FusedMBConv(8, 8, 3, 1, 2, 0.25)):
        block = randomize(block, 15)
        x = torch.randn(1, 8, 7, 9, generator=g)
        kept = x.clone()
        want = plain(block, x)
        with torch.inference_mode():
            got = block(x)
        assert torch.equal(x, kept)
        torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
    from mestereo.models.convex_upsample import convex_upsample

    mask = torch.randn(1, 36, 4, 5, generator=g)
    kept = mask.clone()
    with torch.no_grad():
        convex_upsample(torch.rand(1, 1, 4, 5, generator=g), mask, 2)
    assert torch.equal(mask, kept)


def test_hints_beside_the_encoder_or_before_it_give_the_same_disparities(monkeypatch):
    pytest.importorskip("cv2")
    import os

    net = Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, decoder={"channels": 32, "min_channels": 4},
                 matching=TINY_MATCHING, guidance={"sgbm": {"num_disparities": 16}})
    net = randomize(net, 16)
    pair = torch.rand(1, 2, 3, 32, 64, generator=torch.Generator().manual_seed(17))
    outs = []
    for cores in (1, 64):  # no spare core: SGBM first; spare cores: SGBM in a thread beside the encoder
        monkeypatch.setattr(os, "cpu_count", lambda cores=cores: cores)
        with torch.inference_mode():
            outs.append(net(pair))
    torch.testing.assert_close(outs[0], outs[1], atol=0, rtol=0)
