"""LearnedFusion: the interface of DisparityFusion, weights that are a softmax over the exposures (0 at holes,
equivariant to their order), the blends, gradients, and the shipped weights."""

import copy
import pickle
import re
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
from helpers import assert_gradcheck
from hydra.utils import instantiate
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo import DisparityFusion, LearnedFusion, StereoFusionPipeline
from mestereo.config import compose
from mestereo.fusion.learned import (
    FEATURES,
    FusionNet,
    Residual,
    conv1x1,
    fusion_features,
    half_linear,
    masked_softmax,
    read_weights_info,
    shipped_weights,
    stack_median,
    weighted_mean,
)
from mestereo.fusion.weights import weighted_median

NAN = float("nan")
DOCS = Path(__file__).resolve().parents[2] / "docs" / "fusion.md"


def _inputs(b=1, n=3, h=12, w=16, dtype=torch.float32, holes=0.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    d = 5 + 20 * torch.rand(b, n, 1, h, w, generator=g, dtype=dtype)
    if holes:
        d[torch.rand(d.shape, generator=g) < holes] = NAN
    right = d + 0.5 * torch.rand(d.shape, generator=g, dtype=dtype)
    return d, torch.rand(b, n, 3, h, w, generator=g, dtype=dtype), right


def _trained(**kw):
    """A fusion whose network is not at its initial values (random, fixed by the seed)."""
    torch.manual_seed(3)
    f = LearnedFusion(**kw)
    with torch.no_grad():
        for p in f.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return f.eval()


def test_smoke_and_interface():
    f = LearnedFusion()
    d, im, right = _inputs()
    assert f.needs_right and not LearnedFusion(consistency=False).needs_right
    out = f(d, im, right)
    assert out.shape == (1, 1, 12, 16) and out.dtype == d.dtype and out.isfinite().all()
    w = f.weights(d, im, right)
    assert w.shape == d.shape
    torch.testing.assert_close(f.blend(d, w), out)
    assert sum(p.numel() for p in f.parameters()) in range(1_000, 300_000)
    assert len(FEATURES) == fusion_features(d, im, right).shape[2]


@pytest.mark.parametrize(("h", "w"), [(1, 1), (1, 7), (5, 1), (2, 3), (13, 17), (32, 33)])
def test_any_size(h, w):
    d, im, right = _inputs(b=2, n=3, h=h, w=w, holes=0.2)
    f = _trained(fill=True)
    out = f(d, im, right)
    assert out.shape == (2, 1, h, w) and out.isfinite().all()
    weights = f.weights(d, im, right)
    assert weights.shape == (2, 3, 1, h, w)


@given(seed=st.integers(0, 10_000), n=st.integers(2, 5), method=st.sampled_from(["median", "mean"]))
@settings(max_examples=20, deadline=None)
def test_permuting_exposures_permutes_weights_and_leaves_the_fused_map(seed, n, method):
    d, im, right = _inputs(n=n, h=9, w=11, dtype=torch.float64, holes=0.15, seed=seed)
    f = _trained(method=method, fill=True).double()
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed))
    w, wp = f.weights(d, im, right), f.weights(d[:, perm], im[:, perm], right[:, perm])
    torch.testing.assert_close(wp, w[:, perm])
    torch.testing.assert_close(f(d[:, perm], im[:, perm], right[:, perm]), f(d, im, right))


@given(seed=st.integers(0, 10_000), n=st.integers(1, 5))
@settings(max_examples=20, deadline=None)
def test_weights_sum_to_one_and_vanish_on_holes(seed, n):
    d, im, right = _inputs(n=n, h=7, w=10, holes=0.3, seed=seed)
    d[0, :, :, 0, 0] = NAN  # a pixel no exposure has
    w = _trained().weights(d, im, right)
    assert (w >= 0).all()
    torch.testing.assert_close(w.sum(1), torch.ones_like(w.sum(1)))
    holes = d.isnan() & d.isfinite().any(1, keepdim=True)
    assert (w[holes] == 0).all()
    torch.testing.assert_close(w[0, :, 0, 0, 0], torch.full((n,), 1.0 / n))


def test_single_exposure_is_returned_unchanged():
    d, im, right = _inputs(n=1, holes=0.2)
    f = _trained(fill=False)
    torch.testing.assert_close(f(d, im, right), d[:, 0], equal_nan=True)
    filled = _trained(fill=True)(d, im, right)
    assert filled.isfinite().all()
    known = d[:, 0].isfinite()
    torch.testing.assert_close(filled[known], d[:, 0][known])


def test_identical_exposures_fuse_to_their_map():
    d, im, right = _inputs(n=1, h=10, w=12)
    d3, im3, r3 = d.expand(1, 3, 1, 10, 12), torch.rand(1, 3, 3, 10, 12), right.expand(1, 3, 1, 10, 12)
    for method in ("median", "mean"):
        torch.testing.assert_close(_trained(method=method)(d3, im3, r3), d[:, 0])


def test_holes_are_nan_without_fill_and_filled_with_it():
    d, im, right = _inputs(holes=0.3)
    d[..., 4:7, 5:9] = NAN
    out = _trained(fill=False)(d, im, right)
    assert out[..., 4:7, 5:9].isnan().all() and out.isnan().sum() >= 12
    assert _trained(fill=True)(d, im, right).isfinite().all()


def test_median_blend_is_the_weighted_median_and_mean_the_weighted_mean():
    d, im, right = _inputs(holes=0.2)
    f = _trained(fill=False)
    w = f.weights(d, im, right)
    torch.testing.assert_close(f.blend(d, w), weighted_median(d, w), equal_nan=True)
    f.method = "mean"
    expected = (w * d.nan_to_num()).sum(1) / (w * d.isfinite()).sum(1)
    torch.testing.assert_close(f.blend(d, w), expected, equal_nan=True)


def test_masked_softmax_against_hand_values():
    logits = torch.tensor([0.0, 1.0, 2.0]).view(1, 3, 1, 1, 1)
    valid = torch.tensor([True, False, True]).view(1, 3, 1, 1, 1)
    e = torch.tensor([1.0, 0.0, 2.718281828**2])
    torch.testing.assert_close(masked_softmax(logits, valid).flatten(), e / e.sum())


@pytest.mark.parametrize("holes", [0.0, 0.3])
def test_the_no_hole_shortcuts_equal_the_masked_formulas_bit_for_bit(holes):
    # a dense matcher (SGBM + WLS, the apps' default) takes the shortcuts; with holes the masked path runs
    g = torch.Generator().manual_seed(3)
    d = 5 + 50 * torch.rand(2, 3, 1, 9, 11, generator=g)
    d[torch.rand(d.shape, generator=g) < holes] = NAN
    logits, valid = torch.randn(d.shape, generator=g), d.isfinite()
    reference_w = logits.masked_fill(~valid, float("-inf")).masked_fill(~valid.any(1, keepdim=True), 0.0).softmax(1)
    w = masked_softmax(logits, valid)
    assert torch.equal(w, reference_w)
    wm = w.masked_fill(~valid, 0.0)
    total = wm.sum(1)
    reference = ((wm * d.nan_to_num(0.0)).sum(1) / total.masked_fill(total <= 0, 1.0)).masked_fill(
        ~valid.any(1), NAN)
    torch.testing.assert_close(weighted_mean(d, w), reference, rtol=0, atol=0, equal_nan=True)
    zero = torch.zeros_like(w)  # no weight anywhere: the total's guard keeps the result finite
    assert weighted_mean(d.nan_to_num(1.0), zero).eq(0).all()


def test_stack_median_and_weighted_mean_hand_values():
    d = torch.tensor([1.0, NAN, 3.0, 10.0, 20.0, 30.0]).view(2, 1, 1, 1, 3)
    torch.testing.assert_close(stack_median(d).flatten(), torch.tensor([1.0, 20.0]))
    assert stack_median(torch.full((1, 2, 1, 2, 2), NAN)).item() == 1.0
    w = torch.tensor([0.25, 0.75]).view(1, 2, 1, 1, 1)
    torch.testing.assert_close(weighted_mean(torch.tensor([4.0, 8.0]).view(1, 2, 1, 1, 1), w).item(), 7.0)


def test_features_are_finite_and_follow_their_definitions():
    d, im, right = _inputs(holes=0.2)
    f = fusion_features(d, im, right)
    assert f.isfinite().all()
    valid = f[:, :, FEATURES.index("valid")]
    torch.testing.assert_close(valid, d.isfinite().float()[:, :, 0])
    grey = f[:, :, FEATURES.index("grey")]
    torch.testing.assert_close(grey, 0.299 * im[:, :, 0] + 0.587 * im[:, :, 1] + 0.114 * im[:, :, 2], atol=2e-3, rtol=0)
    # without the right view the consistency channel is 0
    assert (fusion_features(d, im)[:, :, FEATURES.index("consistency")] == 0).all()


def test_features_written_into_a_given_tensor_and_a_kept_one_between_calls():
    d, im, right = _inputs(holes=0.2)
    want = fusion_features(d, im, right)
    out = torch.full_like(want, float("nan"))
    assert fusion_features(d, im, right, out=out) is out and torch.equal(out, want)
    with pytest.raises(ValueError, match="out must have shape"):
        fusion_features(d, im, right, out=torch.empty(1, 2, 3))
    with pytest.raises(ValueError, match="out must have shape"):
        fusion_features(d, im, right, out=want.double())
    # in inference the fusion keeps its features' tensor: a second stack, then a stack of another size, give what
    # a fresh fusion gives them
    fusion, fresh = _trained(), _trained()
    d2, im2, right2 = _inputs(seed=3, holes=0.4)
    d3, im3, right3 = (t[..., :9, :11].contiguous() for t in (d2, im2, right2))
    with torch.inference_mode():
        fusion(d, im, right)
        for stack in ((d2, im2, right2), (d3, im3, right3)):
            assert torch.equal(fusion(*stack).nan_to_num(-1), copy.deepcopy(fresh)(*stack).nan_to_num(-1))
    with torch.no_grad():  # after inference mode, under no_grad: its kept tensor was made in the other mode
        assert torch.equal(fusion(d2, im2, right2).nan_to_num(-1), fresh(d2, im2, right2).nan_to_num(-1))


def _reference_net(net: FusionNet, features: torch.Tensor) -> torch.Tensor:
    """FusionNet as its docstring defines it, op by op: 2x2 means, the stem, Deep Sets context as a 1x1
    convolution of the concatenation [x, mean, max], the U-Net with a concatenated skip, the per-pixel term."""
    def context(module, x):
        n = x.shape[1]
        joined = torch.cat([x, x.mean(1, keepdim=True).expand_as(x), x.amax(1, keepdim=True).expand_as(x)], 2)
        return x + F.relu(module.mix(joined.flatten(0, 1)).unflatten(0, (x.shape[0], n)))

    b, n, c, h, w = features.shape
    x = features.flatten(0, 1)
    s1 = F.relu(net.stem(F.avg_pool2d(x, 2, ceil_mode=True)))
    s1 = context(net.context1, s1.unflatten(0, (b, n))).flatten(0, 1)
    s2 = F.relu(net.body(F.relu(net.down(s1))))
    s2 = context(net.context2, s2.unflatten(0, (b, n))).flatten(0, 1)
    u = F.interpolate(s2, size=s1.shape[-2:], mode="bilinear", align_corners=False)
    u = F.relu(net.up(torch.cat([s1, u], 1)))
    u = context(net.context3, u.unflatten(0, (b, n))).flatten(0, 1)
    logits = F.interpolate(net.head(u), size=(h, w), mode="bilinear", align_corners=False) + net.pixel(x)
    return logits.unflatten(0, (b, n))


@pytest.mark.parametrize(("h", "w"), [(2, 2), (5, 4), (6, 9), (13, 17), (31, 1), (1, 8), (3, 3)])
def test_network_equals_its_definition_op_by_op(h, w):
    # the fast forward (one strided pass for the 2x2 means and the stem, split 1x1 convolutions, the skip's
    # convolution before its upsampling) computes the plain formulation
    torch.manual_seed(h * 100 + w)
    net = FusionNet(6, (4, 5)).double()
    for param in net.parameters():
        param.data.normal_(0, 0.5)
    x = torch.randn(2, 3, 6, h, w, dtype=torch.float64)
    with torch.no_grad():
        assert torch.allclose(net(x), _reference_net(net, x), atol=1e-10)
    weight, bias = torch.randn(3, 6, 1, 1, dtype=torch.float64), torch.randn(3, dtype=torch.float64)
    ref = F.conv2d(F.avg_pool2d(x.flatten(0, 1), 2, ceil_mode=True), weight, bias)
    assert torch.allclose(half_linear(x.flatten(0, 1), weight, bias), ref, atol=1e-12)
    # the 1x1 convolutions as batched matrix products, also for a sliced (non-contiguous) weight
    wide = torch.randn(4, 12, 1, 1, dtype=torch.float64)
    flat = x.flatten(0, 1)
    assert torch.allclose(conv1x1(flat, wide[:, 6:]), F.conv2d(flat, wide[:, 6:]), atol=1e-12)
    assert torch.allclose(conv1x1(flat, weight, bias), F.conv2d(flat, weight, bias), atol=1e-12)


def test_gradcheck_network():
    torch.manual_seed(0)
    net = FusionNet(5, (2, 3)).double()
    assert_gradcheck(net, [torch.rand(1, 2, 5, 6, 7)], wrt=[0])
    x = torch.rand(1, 3, 5, 5, 6, dtype=torch.float64)
    for name in ("stem.weight", "context2.mix.weight", "head.bias"):
        param = dict(net.named_parameters())[name]
        assert_gradcheck(lambda p, name=name: torch.func.functional_call(net, {name: p}, (x,)), [param], wrt=[0])


def test_gradcheck_weights_and_blend():
    d = 5 + 10 * torch.rand(1, 3, 1, 5, 6, dtype=torch.float64)
    d[0, 1, 0, 2, 3] = NAN
    valid = d.isfinite()

    def fused(logits):
        return weighted_mean(d, masked_softmax(logits, valid))

    assert_gradcheck(fused, [torch.randn(1, 3, 1, 5, 6)], wrt=[0])
    torch.manual_seed(0)
    residual = Residual().double()
    with torch.no_grad():
        residual.conv2.weight.normal_()  # a residual that is not zero
    w = masked_softmax(torch.randn(1, 3, 1, 5, 6, dtype=torch.float64), valid)
    assert_gradcheck(lambda x: residual(d, w, x), [8 + torch.rand(1, 1, 5, 6)], wrt=[0])


def test_gradient_reaches_every_parameter():
    f = LearnedFusion(method="mean", residual=True, fill=False)
    with torch.no_grad():
        f.residual.conv2.weight.fill_(0.01)
    d, im, right = _inputs(holes=0.1)
    f(d, im, right).nansum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in f.parameters())


def test_untrained_residual_changes_nothing():
    d, im, right = _inputs(holes=0.1)
    plain, with_residual = _trained(fill=False), _trained(fill=False)
    with_residual.residual = Residual()
    torch.testing.assert_close(with_residual(d, im, right), plain(d, im, right), equal_nan=True)


BAD_INPUTS = {
    "disparities 4-D": lambda d, im, r: (d[:, 0], im, None),
    "images 4-D": lambda d, im, r: (d, im[:, 0], None),
    "images not RGB": lambda d, im, r: (d, im[:, :, :2], None),
    "integer disparities": lambda d, im, r: (d.long(), im, None),
    "integer images": lambda d, im, r: (d, (im * 255).to(torch.uint8), None),
    "images above 1": lambda d, im, r: (d, im + 1.5, None),
    "different N": lambda d, im, r: (d, im[:, :2], None),
    "different size": lambda d, im, r: (d, im[..., :-1], None),
    "right of another shape": lambda d, im, r: (d, im, r[..., :-1]),
    "not a tensor": lambda d, im, r: (d.numpy(), im, None),
    "no right view": lambda d, im, r: (d, im, None),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_inputs_give_the_errors_of_disparity_fusion(case):
    d, im, right = _inputs()
    args = BAD_INPUTS[case](d, im, right)
    reference = DisparityFusion(consistency=1.0)
    with pytest.raises((ValueError, TypeError)) as expected:
        reference(*args)
    with pytest.raises(type(expected.value), match=re.escape(str(expected.value))):
        LearnedFusion()(*args)
    with pytest.raises(type(expected.value), match=re.escape(str(expected.value))):
        LearnedFusion().weights(*args)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [({"method": "pyramid"}, "method"), ({"window": 4}, "window"), ({"sigma": 0}, "sigma"),
     ({"tau": -1.0}, "tau"), ({"fill_sigma": 0.0}, "fill_sigma"), ({"channels": (8,)}, "channels"),
     ({"response": "nonsense"}, "response")],
)
def test_bad_settings_name_themselves(kwargs, word):
    with pytest.raises(ValueError, match=word):
        LearnedFusion(**kwargs)


def test_weights_file_that_does_not_fit_names_the_keys(tmp_path):
    from safetensors.torch import save_file

    path = tmp_path / "other.safetensors"
    save_file({"net.nothing": torch.zeros(1)}, str(path))
    with pytest.raises(ValueError, match="missing"):
        LearnedFusion(weights=path)
    with pytest.raises(FileNotFoundError):
        LearnedFusion(weights=tmp_path / "none.safetensors")


def test_copies_and_pickles_after_a_call():
    f = _trained(fill=True)
    d, im, right = _inputs(holes=0.2)
    out = f(d, im, right)
    for clone in (copy.deepcopy(f), pickle.loads(pickle.dumps(f))):
        torch.testing.assert_close(clone(d, im, right), out)


def test_pipeline_takes_it_as_it_is():
    class Shift(torch.nn.Module):
        def forward(self, pair):
            return pair.new_full((pair.shape[0], 1, *pair.shape[-2:]), 4.0)

    stack = torch.rand(1, 3, 2, 3, 16, 20)
    out = StereoFusionPipeline(Shift(), _trained())(stack, return_intermediates=True)
    torch.testing.assert_close(out["disparity"], torch.full((1, 1, 16, 20), 4.0))
    assert out["weights"].shape == (1, 3, 1, 16, 20) and "disparities_right" in out


def test_the_fill_uses_the_left_images_of_the_weights_it_blends():
    from mestereo.fusion.holes import fill_holes

    d, im, right = _inputs(holes=0.1)
    d[..., 3:8, 4:10] = NAN
    f = _trained(fill=True)
    w = f.weights(d, im, right)
    raw = _trained(fill=False).blend(d, w)
    torch.testing.assert_close(f.blend(d, w), fill_holes(raw, raw.isfinite(), im))
    torch.testing.assert_close(f.blend(d, w.clone()), fill_holes(raw, raw.isfinite(), None))
    torch.testing.assert_close(f.blend(d, w.clone(), im), fill_holes(raw, raw.isfinite(), im))


def test_shipped_presets_compose_and_load():
    for name in ("learned", "learned_sgbm_wls", "learned_du2cnn", "learned_du2cnn_guided"):
        fusion = instantiate(compose(["backend=sgbm", f"fusion={name}"]).fusion)
        assert isinstance(fusion, LearnedFusion) and fusion.fill
        info = read_weights_info(compose([f"fusion={name}"]).fusion.weights)
        assert {"command", "data", "scores"} <= set(info) and "fit_fusion" in info["command"]
        assert shipped_weights(compose([f"fusion={name}"]).fusion.weights).is_file()


def _half_size_sample():
    from mestereo.data import sample_motorcycle

    item = sample_motorcycle()
    stereo = item["stereo"]
    n, v, c, h, w = stereo.shape
    half = F.avg_pool2d(stereo.reshape(n * v, c, h, w), 2).reshape(n, v, c, h // 2, w // 2)
    gt = item["disparity"][:, : 2 * (h // 2) : 2, : 2 * (w // 2) : 2] / 2
    return half, gt


def test_shipped_weights_reproduce_the_documented_figure_on_the_half_size_sample():
    pytest.importorskip("cv2")
    from mestereo.fusion.fit import hard_bad

    match = re.search(r"half-size sample.*?bad-2 of ([0-9.]+) \(tolerance ([0-9.]+)\)", DOCS.read_text(), re.S)
    assert match, "docs/fusion.md states no half-size figure"
    figure, tolerance = float(match.group(1)), float(match.group(2))
    stack, gt = _half_size_sample()
    pipeline = instantiate(compose(["backend=sgbm", "fusion=learned", "fusion.fill=false"]).pipeline).eval()
    with torch.inference_mode():
        fused = pipeline(stack[None])[0]
    assert abs(hard_bad(fused, gt) - figure) <= tolerance


def test_weights_that_do_not_fit_give_a_clear_error(tmp_path):
    from safetensors.torch import save_file

    with pytest.raises(FileNotFoundError, match="not found"):
        LearnedFusion(weights=tmp_path / "absent.safetensors")
    wide = tmp_path / "wide.safetensors"
    save_file(LearnedFusion(channels=[16, 32]).state_dict(), str(wide))
    with pytest.raises(ValueError, match=r"net\.stem\.weight \(16, 13, 1, 1\) \(this fusion: \(8, 13, 1, 1\)\)"):
        LearnedFusion(weights=wide)
    assert LearnedFusion(weights=wide, channels=[16, 32]).net.stem.weight.shape == (16, 13, 1, 1)
    save_file({**LearnedFusion().state_dict(), "net.extra": torch.zeros(1)}, str(tmp_path / "extra.safetensors"))
    with pytest.raises(ValueError, match=r"unexpected \['net\.extra'\]"):
        LearnedFusion(weights=tmp_path / "extra.safetensors")
    damaged = tmp_path / "damaged.safetensors"
    damaged.write_bytes(wide.read_bytes()[:100])
    with pytest.raises(ValueError, match="cannot read learned fusion weights"):
        LearnedFusion(weights=damaged)
