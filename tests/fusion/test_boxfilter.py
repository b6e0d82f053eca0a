import cv2
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from kornia.filters import box_blur

from mestereo.fusion.boxfilter import BoxMean, box_mean, box_sum

CV_BORDERS = {"reflect": cv2.BORDER_REFLECT_101, "replicate": cv2.BORDER_REPLICATE, "constant": cv2.BORDER_CONSTANT}


def test_smoke_and_cardinality():
    x = torch.rand(2, 3, 1, 9, 11)
    assert box_mean(x, 7).shape == x.shape
    assert box_sum(x[:, 0], 3).shape == (2, 1, 9, 11)
    assert torch.equal(box_sum(x, 1), x)


@pytest.mark.parametrize("border", ["reflect", "replicate", "constant"])
@pytest.mark.parametrize("window", [3, 5, 7, 9])
@pytest.mark.parametrize("size", [(12, 17), (5, 4), (2, 3), (1, 6)])
def test_box_mean_equals_opencv_blur(border, window, size):
    x = np.random.default_rng(window + size[0]).random(size, dtype=np.float32)
    ref = cv2.blur(x, (window, window), borderType=CV_BORDERS[border])
    ours = box_mean(torch.from_numpy(x)[None, None], window, border)[0, 0].numpy()
    np.testing.assert_allclose(ours, ref, rtol=0, atol=3e-7)


@pytest.mark.parametrize("border", ["reflect", "replicate"])
@pytest.mark.parametrize("window", [3, 7, 11])
def test_box_mean_equals_kornia_box_blur(border, window):
    # the convolution it replaces in the confidence measures
    x = torch.rand(3, 2, 20, 23, generator=torch.Generator().manual_seed(window))
    torch.testing.assert_close(box_mean(x, window, border), box_blur(x, window, border_type=border), rtol=0, atol=3e-7)


@given(h=st.integers(1, 9), w=st.integers(1, 9), k=st.sampled_from([1, 3, 5, 7]), seed=st.integers(0, 1000))
@settings(max_examples=40, deadline=None)
def test_box_sum_of_integers_is_the_exact_window_sum(h, w, k, seed):
    # small integers add exactly in float32: the doubling sums must give the plain sum of the window
    x = torch.randint(-50, 50, (1, 1, h, w), generator=torch.Generator().manual_seed(seed)).float()
    r = k // 2
    padded = torch.nn.functional.pad(x, (r, r, r, r), mode="replicate")
    naive = torch.zeros_like(x)
    for dy in range(k):
        for dx in range(k):
            naive += padded[..., dy : dy + h, dx : dx + w]
    assert torch.equal(box_sum(x, k, "replicate"), naive)


def test_gradcheck():
    x = torch.rand(1, 2, 6, 7, dtype=torch.float64, requires_grad=True)
    for border in ("reflect", "replicate", "constant"):
        assert torch.autograd.gradcheck(lambda t, b=border: box_mean(t, 5, b), (x,))


def test_exceptions_name_the_argument():
    with pytest.raises(ValueError, match="window"):
        box_mean(torch.rand(1, 1, 4, 4), 4)
    with pytest.raises(ValueError, match="border"):
        box_mean(torch.rand(1, 1, 4, 4), 3, "wrap")
    with pytest.raises(TypeError):
        box_mean(torch.ones(1, 1, 4, 4, dtype=torch.int64), 3)


def test_module_matches_functional_and_keeps_dtype():
    x = torch.rand(1, 3, 8, 8, dtype=torch.float64)
    out = BoxMean(5, "replicate")(x)
    assert out.dtype == torch.float64
    assert torch.equal(out, box_mean(x, 5, "replicate"))
