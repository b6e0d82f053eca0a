import numpy as np
import pytest
import torch
from _hdr_stacks import as_levels, random_stack

from mestereo.hdr import calibrate_debevec, sample_grid

cv2 = pytest.importorskip("cv2")


def _opencv_log_response(stack, times, samples=70, smoothness=10.0):
    response = cv2.createCalibrateDebevec(samples, smoothness, False).process(stack, times)
    return np.log(response.reshape(256, 3))


def _check_against_opencv(stack, times, samples=70, smoothness=10.0):
    ours = np.log(calibrate_debevec(as_levels(stack), torch.from_numpy(times), samples, smoothness).numpy())
    ref = _opencv_log_response(stack, times, samples, smoothness)
    assert np.abs(ours[128]).max() < 1e-5  # g(128) = 0 holds exactly here
    # OpenCV's float32 solve meets its weight-1 anchor row only to a few hundredths (a near-constant
    # offset); on its own anchor the curves agree
    assert np.abs(ref[128]).max() < 0.06
    assert np.abs(ours - (ref - ref[128]))[1:255].max() <= 0.02
    return ours, ref


def test_matches_opencv_on_the_sample(sample_bracket):
    ours, ref = _check_against_opencv(*sample_bracket)
    assert np.abs(ours - ref)[1:255].max() <= 0.05  # raw, OpenCV's offset included


@pytest.mark.parametrize(("h", "w", "n", "samples", "smoothness"),
                         [(37, 53, 3, 70, 10.0), (61, 47, 5, 70, 10.0), (13, 200, 2, 50, 3.0), (200, 11, 4, 100, 30.0)])
def test_matches_opencv_on_random_stacks_of_odd_sizes(h, w, n, samples, smoothness):
    stack, times = random_stack(h, w, n, seed=h * w)
    _check_against_opencv(stack, times, samples, smoothness)


def test_response_increases_on_a_clean_gamma_bracket():
    stack, times = random_stack(64, 64, 5, seed=1)
    g = np.log(calibrate_debevec(as_levels(stack), torch.from_numpy(times)).numpy())
    # a gamma 2.2 camera: g(z) = 2.2 ln(z / 128) up to the smoothing
    z = np.arange(40, 240)
    assert np.abs(g[z] - 2.2 * np.log(z / 128)[:, None]).max() < 0.1


def test_sample_grid_is_opencvs():
    rows, cols = sample_grid(500, 741, 70)
    # by hand: floor(sqrt(70 * 741 / 500)) = 10 columns 74 px apart, 70 // 10 = 7 rows 71 px apart, from half a step
    assert rows.numel() == 70
    assert sorted(set(cols.tolist())) == [37 + 74 * i for i in range(10)]
    assert sorted(set(rows.tolist())) == [35 + 71 * j for j in range(7)]
    assert (rows[:2].tolist(), cols[:2].tolist()) == ([35, 106], [37, 37])  # x outer, y inner
    # points beyond the image are dropped: 1 column, 3 rows of points on a 3 x 1 image
    rows, cols = sample_grid(3, 1, 3)
    assert rows.tolist() == [0, 1, 2] and cols.tolist() == [0, 0, 0]


def test_bad_inputs_name_the_argument():
    stack = torch.randint(0, 256, (3, 3, 8, 8), dtype=torch.uint8)
    with pytest.raises(TypeError, match="stack_u8 must be a uint8"):
        calibrate_debevec(stack.float() / 255, [1.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="stack_u8 must have shape"):
        calibrate_debevec(stack[0], [1.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="times must have one time per exposure"):
        calibrate_debevec(stack, [1.0, 2.0])
    with pytest.raises(ValueError, match="times must be finite and > 0"):
        calibrate_debevec(stack, [1.0, 0.0, 4.0])
    with pytest.raises(ValueError, match="samples"):
        calibrate_debevec(stack, [1.0, 2.0, 4.0], samples=0)
    with pytest.raises(ValueError, match="smoothness"):
        calibrate_debevec(stack, [1.0, 2.0, 4.0], smoothness=-1.0)
