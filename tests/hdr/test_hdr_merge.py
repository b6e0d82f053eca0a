import numpy as np
import pytest
import torch
from _hdr_stacks import as_unit, random_stack
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.hdr import (
    HDRMerge,
    calibrate_debevec,
    default_response,
    merge_debevec,
    merge_robertson,
    monotone_log_response,
)
from mestereo.hdr.levels import hat_weights, robertson_weights

cv2 = pytest.importorskip("cv2")

MERGES = {"debevec": (merge_debevec, cv2.createMergeDebevec), "robertson": (merge_robertson, cv2.createMergeRobertson)}


def _relative_error(ours, ref):
    return np.abs(ours - ref) / np.maximum(np.abs(ref), 1e-30)


def _ours(method, stack, times, response=None):
    merge = MERGES[method][0]
    r = None if response is None else torch.from_numpy(response)
    return merge(as_unit(stack), torch.from_numpy(times), r)[0].permute(1, 2, 0).numpy()


def _opencv(method, stack, times, response=None):
    cvm = MERGES[method][1]()
    out = cvm.process(stack, times) if response is None else cvm.process(stack, times, response.reshape(256, 1, 3))
    return out.reshape(stack[0].shape)


@pytest.mark.parametrize("method", ["debevec", "robertson"])
@pytest.mark.parametrize(("h", "w", "n"), [(1, 1, 2), (37, 53, 3), (61, 47, 5), (9, 130, 4)])
def test_matches_opencv_on_random_stacks_of_odd_sizes(method, h, w, n):
    stack, times = random_stack(h, w, n, seed=h + w + n)
    rng = np.random.default_rng(n)
    for response in (None, np.sort(rng.random((256, 3)).astype(np.float32) * 5 + 0.01, axis=0)):
        rel = _relative_error(_ours(method, stack, times, response), _opencv(method, stack, times, response))
        assert np.percentile(rel, 99) <= 1e-3 and rel.max() <= 1e-3


def test_matches_opencv_on_the_sample_with_opencvs_calibrated_response(sample_bracket):
    stack, times = sample_bracket
    response = cv2.createCalibrateDebevec(70, 10.0, False).process(stack, times).reshape(256, 3)
    stack = [np.ascontiguousarray(image[100:300, 200:500]) for image in stack]  # shadows to highlights
    for method in MERGES:
        rel = _relative_error(_ours(method, stack, times, response), _opencv(method, stack, times, response))
        assert np.percentile(rel, 99) <= 1e-3 and rel.max() <= 1e-3


def test_matches_opencv_with_the_calibrated_response_on_a_bracket():
    stack, times = random_stack(48, 71, 3, seed=3)
    response = calibrate_debevec(torch.from_numpy(np.stack(stack)).permute(0, 3, 1, 2), times).numpy()
    rel = _relative_error(_ours("debevec", stack, times, response), _opencv("debevec", stack, times, response))
    assert np.percentile(rel, 99) <= 1e-3


def test_pixels_saturated_in_every_exposure():
    stack, times = random_stack(5, 6, 3, seed=0)
    for image in stack:
        image[0, 0] = 255
        image[0, 1] = 0
    response = np.linspace(0.1, 3.0, 256, dtype=np.float32)[:, None].repeat(3, 1)
    deb = _ours("debevec", stack, times, response)
    # Debevec: equal tiny weights, the mean over exposures of g(255) - ln t
    np.testing.assert_allclose(deb[0, 0], np.exp(np.log(3.0) - np.log(times).mean()), rtol=1e-5)
    np.testing.assert_allclose(deb[0, 1], np.exp(np.log(0.1) - np.log(times).mean()), rtol=1e-5)
    np.testing.assert_allclose(deb[0, :2], _opencv("debevec", stack, times, response)[0, :2], rtol=1e-5)
    # Robertson: zero weights, zero radiance, as OpenCV
    rob = _ours("robertson", stack, times, response)
    assert (rob[0, :2] == 0).all() and (_opencv("robertson", stack, times, response)[0, :2] == 0).all()


def test_weight_tables_are_opencvs():
    w = hat_weights(torch.float64)
    assert w[1:255].tolist() == [float(z if z < 128 else 255 - z) for z in range(1, 255)]
    assert w[0] == w[255] == 1e-6
    r = robertson_weights(torch.float64)
    z = np.arange(256)
    e4 = np.exp(4.0)
    np.testing.assert_allclose(r.numpy(), np.maximum(np.exp(-(z / 63.75 - 2) ** 2) * e4 / (e4 - 1) - 1 / (e4 - 1), 0),
                               atol=1e-15)
    assert r[0] == r[255] == 0 and abs(r[127] - 1) < 1e-4


@settings(max_examples=25, deadline=None)
@given(levels=st.lists(st.integers(0, 255), min_size=3, max_size=3), n=st.integers(1, 4),
       t=st.floats(1e-3, 1e3), k=st.floats(1e-2, 1e2), method=st.sampled_from(["debevec", "robertson"]))
def test_identical_exposures_give_the_response_over_time_and_times_scale_out(levels, n, t, k, method):
    z = torch.tensor(levels, dtype=torch.float64)
    if method == "robertson":  # levels with zero Robertson weight give 0 (tested above)
        z = z.clamp(1, 254)
    stack = (z / 255).reshape(1, 1, 3, 1, 1).expand(1, n, 3, 1, 1)
    response = torch.linspace(0.05, 4.0, 256, dtype=torch.float64)[:, None].repeat(1, 3) ** 1.7
    merge = MERGES[method][0]
    out = merge(stack, torch.full((n,), t, dtype=torch.float64), response).flatten()
    expect = response[z.long(), [0, 1, 2]] / t
    torch.testing.assert_close(out, expect, rtol=1e-9, atol=0)
    times = torch.logspace(-1, 1, n, dtype=torch.float64)
    torch.testing.assert_close(merge(stack, times * k, response), merge(stack, times, response) / k, rtol=1e-9, atol=0)


def test_batched_times():
    stack = torch.rand(2, 3, 3, 4, 5, dtype=torch.float64)
    times = torch.tensor([[0.5, 1.0, 2.0], [0.1, 1.0, 10.0]], dtype=torch.float64)
    out = merge_debevec(stack, times)
    for b in range(2):
        torch.testing.assert_close(out[b : b + 1], merge_debevec(stack[b : b + 1], times[b]))


def test_gradcheck_debevec_in_the_stack_and_the_response():
    stack = (0.02 + 0.96 * torch.rand(1, 3, 3, 3, 4, dtype=torch.float64)).requires_grad_()
    response = (torch.linspace(0.1, 3.0, 256, dtype=torch.float64)[:, None].repeat(1, 3)).requires_grad_()
    times = torch.tensor([0.25, 1.0, 4.0], dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda s, r: merge_debevec(s, times, r), (stack, response), fast_mode=True)


def test_gradcheck_robertson():
    stack = (0.02 + 0.96 * torch.rand(1, 2, 3, 2, 3, dtype=torch.float64)).requires_grad_()
    response = (torch.linspace(0.1, 3.0, 256, dtype=torch.float64)[:, None].repeat(1, 3)).requires_grad_()
    assert torch.autograd.gradcheck(lambda s, r: merge_robertson(s, [0.5, 2.0], r), (stack, response),
                                    fast_mode=True)


def test_gradcheck_learnable_log_response():
    # steps of about 0.02 in log: a response spanning a few stops, as cameras have
    raw = (np.log(np.expm1(0.02)) + 0.1 * torch.randn(255, 3, dtype=torch.float64)).requires_grad_()
    stack = 0.02 + 0.96 * torch.rand(1, 3, 3, 2, 3, dtype=torch.float64)
    times = torch.tensor([0.25, 1.0, 4.0], dtype=torch.float64)

    def merge(r):
        return merge_debevec(stack, times, monotone_log_response(r).exp())

    assert torch.autograd.gradcheck(merge, (raw,), fast_mode=True)


def test_module_fixed_learnable_and_functional_agree():
    stack = torch.rand(2, 3, 3, 9, 11)
    times = torch.tensor([0.25, 1.0, 4.0])
    response = torch.linspace(0.05, 3.0, 256)[:, None].repeat(1, 3) ** 2.2
    for method, merge in (("debevec", merge_debevec), ("robertson", merge_robertson)):
        fixed = HDRMerge(response, method=method)
        learnable = HDRMerge(response, method=method, learnable=True)
        torch.testing.assert_close(fixed(stack, times), merge(stack, times, response), rtol=0, atol=0)
        torch.testing.assert_close(learnable(stack, times), fixed(stack, times), rtol=1e-4, atol=0)
    assert [n for n, _ in learnable.named_parameters()] == ["raw"]
    assert not list(fixed.parameters())
    # the default is OpenCV's default response
    torch.testing.assert_close(HDRMerge()(stack, times), merge_debevec(stack, times))


def test_learnable_response_stays_increasing_and_learns():
    merge = HDRMerge(learnable=True)
    g = merge.log_response()
    assert (g.diff(dim=0) > 0).all() and torch.allclose(g[128], torch.log(torch.tensor(128.0)))
    stack, times = torch.rand(1, 2, 3, 8, 8), torch.tensor([1.0, 2.0])
    loss = merge(stack, times).mean()
    loss.backward()
    with torch.no_grad():  # one gradient step
        merge.raw -= 10.0 * merge.raw.grad
    assert merge(stack, times).mean() < loss and (merge.log_response().diff(dim=0) > 0).all()


def test_fit_response_learns_a_gamma_camera():
    from mestereo.evaluation.radiance import fit_response

    stack, times = random_stack(32, 32, 4, seed=5)
    merge = fit_response(as_unit(stack)[0].mul(255).round().to(torch.uint8), torch.from_numpy(times),
                         steps=100, lr=0.05, pixels=1024)
    g = merge.log_response().detach().numpy()
    z = np.arange(60, 230)
    # a gamma 2.2 camera: g(z) - g(128) = 2.2 ln(z / 128); the linear start is 1.0 ln(z / 128)
    err = np.abs(g[z] - g[128] - 2.2 * np.log(z / 128)[:, None]).max()
    start = np.abs(np.log(z / 128) - 2.2 * np.log(z / 128)).max()
    assert err < 0.25 * start and (np.diff(g, axis=0) > 0).all()


def test_bad_inputs_name_the_argument():
    stack = torch.rand(1, 3, 3, 4, 4)
    with pytest.raises(ValueError, match="times must have one time per exposure"):
        merge_debevec(stack, [1.0, 2.0])
    with pytest.raises(ValueError, match="times must have one time per exposure"):
        merge_debevec(stack, torch.ones(2, 3))
    with pytest.raises(ValueError, match="times must be finite and > 0"):
        merge_debevec(stack, [1.0, -2.0, 4.0])
    with pytest.raises(TypeError, match="times must be a tensor or a sequence"):
        merge_debevec(stack, "fast")
    with pytest.raises(ValueError, match=r"response must have shape \(256, 3\)"):
        merge_debevec(stack, [1.0, 2.0, 4.0], torch.ones(256, 1))
    with pytest.raises(ValueError, match="response must be finite and > 0"):
        merge_robertson(stack, [1.0, 2.0, 4.0], torch.zeros(256, 3))
    with pytest.raises(ValueError, match="stack must have shape"):
        merge_debevec(stack[0], [1.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="stack must hold finite values in"):
        merge_debevec(stack * 2, [1.0, 2.0, 4.0])
    with pytest.raises(TypeError, match="stack must be a floating-point"):
        merge_debevec((stack * 255).to(torch.uint8), [1.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="method must be one of"):
        HDRMerge(method="mertens")


def test_learnable_robertson_starts_from_opencvs_default_response():
    # OpenCV's default Robertson response z / 128 is 0 at level 0, whose log is -inf
    stack, times = random_stack(37, 53, 4, seed=1)
    for image in stack:
        image[0, 0] = 0  # black in every exposure: no usable exposure, radiance 0
    merge = HDRMerge(method="robertson", learnable=True)
    assert torch.isfinite(merge.raw).all()
    # level 0 starts at half of level 1's radiance (1/256); level 1 and up keep z / 128
    expect = torch.log(torch.tensor([0.5, 1.0, 2.0, 128.0, 255.0]) / 128)[:, None].expand(5, 3)
    torch.testing.assert_close(merge.log_response()[[0, 1, 2, 128, 255]].detach(), expect, rtol=1e-4, atol=1e-5)
    out = merge(as_unit(stack), torch.from_numpy(times))
    out.mean().backward()
    assert torch.isfinite(merge.raw.grad).all() and merge.raw.grad.abs().sum() > 0
    ours, ref = out[0].permute(1, 2, 0).detach().numpy(), _opencv("robertson", stack, times)
    assert np.isfinite(ours).all() and (ours[0, 0] == 0).all() and (ref[0, 0] == 0).all()
    assert _relative_error(ours, ref).max() <= 1e-3  # Robertson gives level 0 no weight: OpenCV's default merge


def test_robertson_takes_a_zero_black_level_given_explicitly():
    stack, times = random_stack(9, 11, 3, seed=2)
    response = default_response("robertson")
    assert (response[0] == 0).all()
    got = merge_robertson(as_unit(stack), torch.from_numpy(times), response)[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(got, _opencv("robertson", stack, times, response.numpy()), rtol=1e-5, atol=0)
    torch.testing.assert_close(HDRMerge(response, method="robertson", learnable=True)(as_unit(stack), times),
                               HDRMerge(method="robertson", learnable=True)(as_unit(stack), times), rtol=0, atol=0)
    # Debevec takes the log of every level, and Robertson's other levels must be > 0
    with pytest.raises(ValueError, match=r"response must be finite and > 0 at every level, got .* at level 0"):
        merge_debevec(as_unit(stack), times, response)
    with pytest.raises(ValueError, match=r"response must be finite and > 0 at every level \(level 0 may be 0\), "
                                         r"got \[0.0, 0.0, 0.0\] at level 1"):
        HDRMerge(torch.cat([response[:1], response[:255]]), method="robertson")
