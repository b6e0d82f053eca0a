import kornia
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.hdr import ReinhardTonemap, tonemap_reinhard


def _reinhard_by_hand(rgb, key, white, delta):
    lum = 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
    scaled = key * lum / np.exp(np.mean(np.log(lum + delta)))
    white = scaled.max() if white is None else white
    display = scaled * (1 + scaled / white**2) / (1 + scaled)
    return np.clip(rgb * display / lum, 0, 1)


@pytest.mark.parametrize(("key", "white"), [(0.18, None), (0.36, 2.0), (0.1, float("inf"))])
def test_matches_the_formula(key, white):
    x = torch.rand(1, 3, 7, 9, dtype=torch.float64) * 100 + 1e-3
    ours = tonemap_reinhard(x, key, white, srgb=False)[0].numpy()
    np.testing.assert_allclose(ours, _reinhard_by_hand(x[0].numpy(), key, white, 1e-6), rtol=1e-10)
    # the sRGB preview is Kornia's encoding of the same
    expect = kornia.color.linear_rgb_to_rgb(torch.from_numpy(ours)[None])
    torch.testing.assert_close(tonemap_reinhard(x, key, white), expect)


@settings(max_examples=20, deadline=None)
@given(scale=st.floats(1e-3, 1e3), seed=st.integers(0, 100))
def test_scale_of_the_radiance_does_not_matter(scale, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(2, 3, 5, 6, generator=g, dtype=torch.float64) * 50 + 0.1
    torch.testing.assert_close(tonemap_reinhard(x * scale, delta=1e-12), tonemap_reinhard(x, delta=1e-12),
                               rtol=1e-7, atol=1e-9)


def test_brightest_pixel_is_white_and_black_stays_black():
    x = torch.rand(1, 3, 4, 4) + 0.1
    x[..., 0, 0] = 0
    x[..., 3, 3] = 100
    out = tonemap_reinhard(x, srgb=False)
    assert (out[..., 0, 0] == 0).all()
    assert torch.isclose(0.2126 * out[0, 0, 3, 3] + 0.7152 * out[0, 1, 3, 3] + 0.0722 * out[0, 2, 3, 3],
                         torch.tensor(1.0))


def test_gradcheck_and_module():
    x = (torch.rand(1, 3, 3, 4, dtype=torch.float64) + 0.1).requires_grad_()
    assert torch.autograd.gradcheck(lambda t: tonemap_reinhard(t, white=5.0), (x,))
    torch.testing.assert_close(ReinhardTonemap(key=0.3)(x), tonemap_reinhard(x, key=0.3))


def test_bad_inputs():
    with pytest.raises(ValueError, match="radiance must have shape"):
        tonemap_reinhard(torch.rand(3, 4, 4))
    with pytest.raises(ValueError, match="radiance must hold finite values"):
        tonemap_reinhard(-torch.rand(1, 3, 4, 4))
    with pytest.raises(ValueError, match="key, delta and white must be > 0"):
        tonemap_reinhard(torch.rand(1, 3, 4, 4), key=0.0)


def test_the_module_checks_its_arguments_when_built():
    with pytest.raises(ValueError, match="key, delta and white must be > 0, got key=-0.2"):
        ReinhardTonemap(key=-0.2)
    with pytest.raises(ValueError, match="white=0.0"):
        ReinhardTonemap(white=0.0)
