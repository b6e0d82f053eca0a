import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo import DisparityFusion
from mestereo.fusion.weights import weighted_median

NAN = float("nan")


def _w(*values):
    return torch.tensor(values).view(1, -1, 1, 1, 1)


def test_weighted_median_by_hand():
    v = _w(1.0, 5.0, 9.0)
    assert weighted_median(v, _w(0.2, 0.2, 0.6)).item() == 9.0
    assert weighted_median(v, _w(0.4, 0.2, 0.4)).item() == 5.0
    assert weighted_median(v, _w(0.5, 0.0, 0.5)).item() == 1.0  # the lower median on a tie
    assert weighted_median(_w(9.0, 1.0, 5.0), _w(0.6, 0.2, 0.2)).item() == 9.0  # order of N does not matter


def test_nan_with_zero_weight_is_skipped_and_all_nan_gives_nan():
    assert weighted_median(_w(NAN, 4.0, 7.0), _w(0.0, 0.3, 0.7)).item() == 7.0
    assert weighted_median(_w(NAN, NAN), _w(0.5, 0.5)).isnan().all()


@given(seed=st.integers(0, 10_000), n=st.integers(1, 5))
@settings(max_examples=30, deadline=None)
def test_it_returns_one_of_the_inputs_and_ignores_their_order(seed, n):
    g = torch.Generator().manual_seed(seed)
    v = torch.rand(2, n, 1, 4, 5, generator=g)
    w = torch.softmax(torch.rand(2, n, 1, 4, 5, generator=g), 1)
    out = weighted_median(v, w)
    assert ((v - out[:, None]).abs().amin(1) == 0).all()
    perm = torch.randperm(n, generator=g)
    torch.testing.assert_close(weighted_median(v[:, perm], w[:, perm]), out, rtol=0, atol=0)


def test_median_fusion_keeps_a_consistent_majority_and_marks_only_all_invalid_pixels():
    d = torch.stack([torch.full((6, 8), 4.0), torch.full((6, 8), 4.0), torch.full((6, 8), 30.0)])[None, :, None]
    d[0, 0, 0, 0, 0] = NAN
    d[0, :, 0, 5, 7] = NAN
    images = torch.full((1, 3, 3, 6, 8), 0.5)
    out = DisparityFusion(method="median")(d, images)
    assert out[0, 0, 5, 7].isnan() and out.isfinite().sum() == 47
    valid = out.isfinite()
    assert (out[valid] == 4.0).all()  # two exposures agree on 4: never averaged with the outlier 30
    assert DisparityFusion(method="median", fill=True)(d, images).isfinite().all()
    with pytest.raises(ValueError, match="method"):
        DisparityFusion(method="mode")


# --- the sorting network against the torch.sort reference ---------------------------------------------

import itertools  # noqa: E402

from mestereo.fusion.weights import (  # noqa: E402
    _NETWORKS,
    MAX_NETWORK_N,
    _weighted_median_network,
    _weighted_median_sort,
)


@pytest.mark.parametrize("n", range(2, MAX_NETWORK_N + 1))
def test_networks_sort_every_zero_one_input_stably(n):
    # the 0-1 principle: a comparator network that sorts every 0/1 sequence sorts everything; tagging
    # each element with its position checks that equal keys keep their order (a stable sort)
    for bits in itertools.product([0, 1], repeat=n):
        items = [(b, i) for i, b in enumerate(bits)]
        for i, j in _NETWORKS[n]:
            if items[j][0] < items[i][0]:
                items[i], items[j] = items[j], items[i]
        assert items == sorted(items)


def _equal_with_nan(a, b):
    return torch.equal(a.isnan(), b.isnan()) and torch.equal(a.nan_to_num(0.0), b.nan_to_num(0.0))


@given(
    seed=st.integers(0, 100_000),
    n=st.integers(1, MAX_NETWORK_N),
    levels=st.sampled_from([3, 1000]),
    nan_share=st.sampled_from([0.0, 0.3]),
    zero_share=st.sampled_from([0.0, 0.4, 1.0]),
    dtype=st.sampled_from([torch.float32, torch.float64]),
)
@settings(max_examples=120, deadline=None)
def test_network_equals_the_sort_reference_bit_for_bit(seed, n, levels, nan_share, zero_share, dtype):
    # few distinct values make ties; NaN values carry weight 0 (as the fusion gives them); zero weights,
    # whole pixels of zero weight and weights of equal size (exact ties at half the total) included
    g = torch.Generator().manual_seed(seed)
    shape = (2, n, 2, 5, 6)
    v = torch.randint(0, levels, shape, generator=g).to(dtype) / 4
    w = torch.randint(0, 4, (2, n, 1, 5, 6), generator=g).to(dtype) / 8
    w = torch.where(torch.rand(w.shape, generator=g) < zero_share, torch.zeros_like(w), w)
    nan = torch.rand(shape, generator=g) < nan_share
    v = torch.where(nan, torch.full_like(v, NAN), v)
    w = torch.where(nan[:, :, :1], torch.zeros_like(w), w)
    ref = _weighted_median_sort(v, w)
    out = _weighted_median_network(v, w)
    assert out.dtype == dtype and out.shape == ref.shape
    assert _equal_with_nan(out, ref)
    assert _equal_with_nan(weighted_median(v, w), ref)


@given(seed=st.integers(0, 10_000), n=st.integers(2, MAX_NETWORK_N))
@settings(max_examples=40, deadline=None)
def test_network_equals_the_reference_on_continuous_values(seed, n):
    g = torch.Generator().manual_seed(seed)
    v = torch.randn(1, n, 1, 7, 9, generator=g) * 30
    w = torch.softmax(torch.randn(1, n, 1, 7, 9, generator=g), 1)
    assert torch.equal(_weighted_median_network(v, w), _weighted_median_sort(v, w))


def test_more_maps_than_the_network_covers_use_the_sort():
    g = torch.Generator().manual_seed(3)
    v = torch.rand(1, MAX_NETWORK_N + 3, 1, 4, 4, generator=g)
    w = torch.rand(1, MAX_NETWORK_N + 3, 1, 4, 4, generator=g)
    assert torch.equal(weighted_median(v, w), _weighted_median_sort(v, w))


def test_infinite_values_and_nan_keep_their_order():
    inf = float("inf")
    v = _w(inf, NAN, 2.0, inf)
    for w in (_w(0.1, 0.0, 0.2, 0.7), _w(0.4, 0.0, 0.1, 0.0), _w(0.0, 0.0, 0.0, 0.0)):
        assert _equal_with_nan(_weighted_median_network(v, w), _weighted_median_sort(v, w))


def test_gradcheck_with_respect_to_the_values():
    # the median passes the picked value's gradient through; the weights only choose
    g = torch.Generator().manual_seed(0)
    v = torch.rand(1, 3, 1, 3, 4, dtype=torch.float64, generator=g).requires_grad_()
    w = torch.softmax(torch.rand(1, 3, 1, 3, 4, dtype=torch.float64, generator=g), 1)
    assert torch.autograd.gradcheck(lambda x: weighted_median(x, w), (v,))
