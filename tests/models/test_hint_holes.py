"""fill_hint_holes: where the matcher left a hole, the guided network's output is bounded by (``cap``) or replaced
with (``background``) the farther of the nearest hints left and right on the row; elsewhere it stays."""

import math

import pytest
import torch
from guided_helpers import assert_training_sees_the_networks_own_output, shifted_pair, tiny_guided
from hypothesis import given, settings
from hypothesis import strategies as st
from test_matching_head import TINY_ENCODER, TINY_MATCHING

from mestereo.models import Du2CNN
from mestereo.stereo.holes import fill_hint_holes, row_background

NAN = float("nan")


def lower_median(values: list[float]) -> float:
    values = sorted(values)
    return values[(len(values) - 1) // 2]


def loop_background(hints: torch.Tensor, window: int = 1, count: int = 1) -> torch.Tensor:
    """The reference: for every hole, walk left and right along its row to the first ``count`` finite hints, take
    each side's lower middle and the smaller of the two sides; a hint is its own background. Then, at the holes,
    the lower middle of the finite values of the ``window`` rows around it (edge rows repeated)."""
    out = torch.full_like(hints, NAN)
    b, _, h, w = hints.shape
    for n in range(b):
        for i in range(h):
            row = hints[n, 0, i].tolist()
            for j in range(w):
                if math.isfinite(row[j]):
                    out[n, 0, i, j] = row[j]
                    continue
                left = [v for v in reversed(row[:j]) if math.isfinite(v)][:count]
                right = [v for v in row[j + 1:] if math.isfinite(v)][:count]
                sides = [lower_median(side) for side in (left, right) if side]
                if sides:
                    out[n, 0, i, j] = min(sides)
    if window == 1:
        return out
    median = out.clone()
    for n in range(b):
        for i in range(h):
            for j in range(w):
                if math.isfinite(hints[n, 0, i, j].item()):
                    continue
                rows = [min(max(i + k, 0), h - 1) for k in range(-(window // 2), window // 2 + 1)]
                values = [v for v in (out[n, 0, r, j].item() for r in rows) if math.isfinite(v)]
                median[n, 0, i, j] = lower_median(values) if values else NAN
    return median


def test_by_hand_the_farther_neighbour_and_rows_without_hints():
    h = torch.tensor([[NAN, 12.0, NAN, NAN, 40.0, NAN], [NAN] * 6]).view(1, 1, 2, 6)
    expected = [12.0, 12.0, 12.0, 12.0, 40.0, 40.0]
    assert row_background(h)[0, 0, 0].tolist() == expected
    assert row_background(h)[0, 0, 1].isnan().all()
    d = torch.tensor([[30.0, 11.0, 5.0, 35.0, 41.0, 50.0], [7.0] * 6]).view(1, 1, 2, 6)
    assert fill_hint_holes(d, h, "cap")[0, 0].tolist() == [[12.0, 11.0, 5.0, 12.0, 41.0, 40.0], [7.0] * 6]
    assert fill_hint_holes(d, h, "background")[0, 0].tolist() == [[12.0, 11.0, 12.0, 12.0, 41.0, 40.0], [7.0] * 6]


def test_infinite_hints_count_as_none_and_a_narrow_output_is_widened():
    h = torch.tensor([float("inf"), 3.0, -float("inf")]).view(1, 1, 1, 3)
    assert row_background(h).flatten().tolist() == [3.0, 3.0, 3.0]
    out = fill_hint_holes(torch.full((1, 1, 1, 3), 9.0, dtype=torch.bfloat16), h, "cap")
    assert out.dtype == torch.float32 and out.flatten().tolist() == [3.0, 9.0, 3.0]


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.integers(1, 9), st.floats(0.0, 1.0), st.sampled_from([1, 3, 5]),
       st.sampled_from([1, 2, 3]), st.integers(0, 2**31 - 1))
def test_matches_the_loop_and_the_rules_hold(rows, cols, share, window, count, seed):
    g = torch.Generator().manual_seed(seed)
    hints = torch.rand(2, 1, rows, cols, generator=g) * 50
    hints[torch.rand(hints.shape, generator=g) >= share] = NAN
    d = torch.rand(2, 1, rows, cols, generator=g) * 50
    background = row_background(hints, window, count)
    torch.testing.assert_close(background, loop_background(hints, window, count), equal_nan=True)
    # a mirrored pair has the mirrored background, an upside-down one the upside-down background
    torch.testing.assert_close(row_background(hints.flip(-1), window, count), background.flip(-1), equal_nan=True)
    if window == 1:
        torch.testing.assert_close(row_background(hints.flip(-2), 1, count), background.flip(-2), equal_nan=True)
    hole, has = ~hints.isfinite(), background.isfinite()
    cap = fill_hint_holes(d, hints, "cap", window, count)
    back = fill_hint_holes(d, hints, "background", window, count)
    for out in (cap, back):
        assert torch.equal(out[~hole], d[~hole]) and torch.equal(out[~has], d[~has])
    assert torch.equal(cap[hole & has], torch.minimum(d, background)[hole & has])
    assert torch.equal(back[hole & has], background[hole & has])


def test_the_median_over_rows_removes_a_stray_hint_and_is_exact_on_a_slanted_surface():
    rows = torch.arange(9.0).view(1, 1, 9, 1) + 20  # the background 20..28 px from top to bottom
    hints = torch.cat([rows, torch.full((1, 1, 9, 3), NAN), rows + 10], dim=-1)  # a hole, a nearer surface
    assert row_background(hints, 5)[0, 0, :, 1:4].tolist() == [[r + 20.0] * 3 for r in range(9)]  # the slant kept
    hints[0, 0, 4, 0] = 2.0  # one stray far match
    assert row_background(hints)[0, 0, 4, 1:4].tolist() == [2.0] * 3  # a single row follows it
    wide = row_background(hints, 3)[0, 0, :, 1]
    assert wide.min() >= 20.0 and wide[4].item() in (23.0, 25.0)  # the median over 3 rows does not


def test_the_median_of_the_nearest_hints_outvotes_a_stray_one_on_the_row():
    h = torch.tensor([30.0, 31.0, 30.0, 2.0, NAN, NAN, 40.0, 41.0, 40.0]).view(1, 1, 1, 9)  # 2: a stray far match
    assert row_background(h)[0, 0, 0, 4:6].tolist() == [2.0, 2.0]
    assert row_background(h, count=3)[0, 0, 0, 4:6].tolist() == [30.0, 30.0]  # median of 2, 30, 31 on the left


def test_gradient_flows_where_the_network_is_kept_and_gradcheck_float64():
    d = torch.tensor([[[[1.0, 5.0, 9.0, 2.5]]]], dtype=torch.float64, requires_grad=True)
    h = torch.tensor([[[[1.5, NAN, NAN, 4.0]]]], dtype=torch.float64)
    fill_hint_holes(d, h, "cap").sum().backward()
    assert d.grad.flatten().tolist() == [1.0, 0.0, 0.0, 1.0]  # both holes are nearer than the background 1.5
    assert torch.autograd.gradcheck(lambda x: fill_hint_holes(x, h, "cap"), (d.detach().requires_grad_(),))


@pytest.mark.parametrize(("hints", "rule", "words"), [
    (torch.zeros(1, 1, 4, 4), "cap", "must have the shape of disparity"),
    (torch.zeros(1, 1, 4, 5), "median", r"rule must be one of \('cap', 'background'\), got 'median'"),
    (torch.zeros(1, 1, 4, 5), None, "rule must be one of .*, got NoneType"),
    (torch.zeros(1, 1, 4, 5, dtype=torch.int64), "cap", "hints"),
])
def test_bad_arguments_are_clear_errors(hints, rule, words):
    with pytest.raises((ValueError, TypeError), match=words):
        fill_hint_holes(torch.zeros(1, 1, 4, 5), hints, rule)


@pytest.mark.parametrize(("window", "error", "words"), [
    (4, ValueError, "window must be an odd number of rows >= 1, got 4"),
    (0, ValueError, "window must be an odd number of rows >= 1, got 0"),
    (3.0, TypeError, "window must be an odd number of rows, got float"),
    (True, TypeError, "window must be an odd number of rows, got bool"),
])
def test_a_bad_window_is_a_clear_error(window, error, words):
    with pytest.raises(error, match=words):
        row_background(torch.zeros(1, 1, 4, 5), window)


@pytest.mark.parametrize(("count", "error", "words"), [
    (0, ValueError, "count must be a number of hints >= 1, got 0"),
    (2.0, TypeError, "count must be a number of hints, got float"),
])
def test_a_bad_count_is_a_clear_error(count, error, words):
    with pytest.raises(error, match=words):
        row_background(torch.zeros(1, 1, 4, 5), count=count)


def test_the_network_takes_the_background_in_the_holes_at_inference_only():
    pytest.importorskip("cv2")
    plain, filling = tiny_guided().eval(), tiny_guided(holes="background").eval()
    filling.load_state_dict(plain.state_dict())
    texture = torch.rand(1, 3, 40, 72, generator=torch.Generator().manual_seed(1))
    texture[..., 10:20, :] = 0.5  # a textureless band: the matcher leaves holes there
    pair = shifted_pair(texture)
    with torch.no_grad():
        hints = plain._hints(pair)
        own, out = plain(pair), filling(pair)
    hole = ~hints.isfinite()
    background = loop_background(hints)
    filled = hole & background.isfinite()
    assert filled.float().mean() > 0.05
    torch.testing.assert_close(out[filled], background[filled])
    torch.testing.assert_close(out[~filled], own[~filled])
    assert_training_sees_the_networks_own_output(filling, plain, pair)


def test_the_option_is_checked():
    with pytest.raises(ValueError, match=r"holes must be one of \('cap', 'background'\), got 'fill'"):
        tiny_guided(holes="fill")
    with pytest.raises(ValueError, match="holes_window must be an odd number of rows >= 1, got 2"):
        tiny_guided(holes="cap", holes_window=2)
    with pytest.raises(ValueError, match="holes needs guidance"):
        Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, matching=TINY_MATCHING, holes="cap")
