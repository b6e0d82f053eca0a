"""The mode-seeking read-out, the hint helpers, the matching head, and Du2CNN with it (plain and guided)."""

import pytest
import torch

from mestereo.models import Du2CNN
from mestereo.models.cost_head import CostVolumeHead, mode_soft_argmax, soft_argmax
from mestereo.models.cost_volume import CostVolume
from mestereo.models.guidance import drop_hints, hint_peaks, pool_hints
from mestereo.models.matching_head import MatchingHead

TINY_MATCHING = {"max_disparity": 16, "refinement": {"iterations": 2, "radius": 2}, "fine": {"channels": 8}}
TINY_ENCODER = {"stem_channels": 8, "widths": [8, 16, 16, 24, 32], "depths": [1, 1, 1, 1, 1],
                "kernels": [3, 3, 3, 3, 3], "strides": [1, 2, 2, 2, 2], "expansions": [1, 2, 2, 2, 2],
                "shared_weights": True}


def _sharp(guided=False, **matching):
    return Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, decoder={"channels": 32, "min_channels": 4},
                  matching=TINY_MATCHING | matching,
                  guidance={"sgbm": {"num_disparities": 16}} if guided else None)


def test_mode_read_out_one_peak_is_sub_pixel_and_equals_the_plain_one():
    logits = torch.full((1, 9, 1, 1), -30.0)
    logits[0, 3], logits[0, 4] = 4.0, 4.0 + torch.log(torch.tensor(3.0))  # weights 1 : 3 between 3 and 4
    assert mode_soft_argmax(logits).item() == pytest.approx(3.75, abs=1e-6)
    assert soft_argmax(logits).item() == pytest.approx(3.75, abs=1e-5)


def test_mode_read_out_two_peaks_picks_the_stronger_one():
    logits = torch.full((1, 12, 1, 1), -30.0)
    logits[0, 2], logits[0, 9] = 6.0, 5.5  # a foreground and a background surface at an edge
    plain, mode = soft_argmax(logits).item(), mode_soft_argmax(logits, radius=1).item()
    assert 4 < plain < 7  # the blend: neither surface
    assert mode == pytest.approx(2.0, abs=1e-3)
    logits[0, 9] = 7.0
    assert mode_soft_argmax(logits, radius=1).item() == pytest.approx(9.0, abs=1e-3)


def test_mode_read_out_gradcheck_float64_and_head_option():
    logits = torch.randn(1, 6, 2, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: mode_soft_argmax(x, 2), (logits,))
    head = CostVolumeHead(6, readout="mode", radius=2)
    volume = CostVolume(logits.detach().float(), spacing=1.0, level=1)
    torch.testing.assert_close(head(volume), mode_soft_argmax(logits.detach().float(), 2))
    with pytest.raises(ValueError, match="readout must be one of"):
        CostVolumeHead(6, readout="median")


def test_pool_hints_and_peaks_by_hand():
    hints = torch.tensor([[[[8.0, float("nan")], [8.0, 4.0]]]])
    value, share = pool_hints(hints, 2)
    assert value.item() == pytest.approx((8 + 8 + 4) / 3 / 2)
    assert share.item() == pytest.approx(0.75)
    peaks = hint_peaks(5, torch.full((1, 1, 1, 1), 2.0), torch.ones(1, 1, 1, 1), width=1.0)
    torch.testing.assert_close(peaks.flatten(), torch.exp(-torch.tensor([4.0, 1, 0, 1, 4]) / 2))
    assert hint_peaks(5, torch.full((1, 1, 1, 1), float("nan")), torch.zeros(1, 1, 1, 1)).abs().sum() == 0


def test_drop_hints_keeps_a_share_and_sometimes_none():
    hints = torch.ones(400, 1, 8, 8)
    dropped = drop_hints(hints, (0.5, 0.8), none=0.25, generator=torch.Generator().manual_seed(0))
    kept = torch.isfinite(dropped).float().mean(dim=(1, 2, 3))
    assert 0.15 < (kept == 0).float().mean() < 0.35
    some = kept[kept > 0]
    assert 0.45 < some.mean() < 0.8 and some.max() < 0.95
    assert bool((dropped[torch.isfinite(dropped)] == 1).all())


def test_head_needs_one_source_of_features_and_refuses_stray_hints():
    with pytest.raises(ValueError, match="give features"):
        MatchingHead(8)
    head = MatchingHead(8, max_disparity=16, features={"channels": (8, 16)})
    with pytest.raises(ValueError, match="guided=False"):
        head(torch.rand(1, 3, 16, 32), torch.rand(1, 3, 16, 32), torch.rand(1, 8, 4, 8), torch.rand(1, 1, 16, 32))


@pytest.mark.parametrize("guided", [False, True])
def test_du2cnn_with_matching_any_size_non_negative_sequence(guided):
    pytest.importorskip("cv2")
    net = _sharp(guided).eval()
    with torch.no_grad():
        pair = torch.rand(2, 2, 3, 37, 53)
        out = net(pair)
        steps = net.sequence(pair)
    assert out.shape == (2, 1, 37, 53) and bool((out >= 0).all())
    assert len(steps) == 1 + 2 + 1  # read-out, two refinements, the full-resolution output
    torch.testing.assert_close(steps[-1], out)


def test_matching_head_gradcheck_float64():
    # one refinement: each update starts from the detached previous estimate (RAFT's gradient stop), which a
    # numerical gradient through two updates would see and the analytical one, by design, does not
    head = MatchingHead(4, max_disparity=8, features={"channels": (2, 4)}, refinement={"iterations": 1, "radius": 1},
                        fine={"channels": 4}).double().eval()
    for p in head.parameters():  # off the zero initialisation of the residual heads
        if p.ndim > 1:
            torch.nn.init.normal_(p, std=0.2)
    left, right = torch.rand(2, 1, 3, 8, 16, dtype=torch.float64)
    context = torch.rand(1, 4, 2, 4, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda c: head(left, right, c)[-1], (context,), atol=1e-5)


def test_guidance_options_are_checked():
    with pytest.raises(ValueError, match="guidance needs a matching head"):
        Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, guidance={})
    with pytest.raises(ValueError, match="unknown guidance options"):
        Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, matching=TINY_MATCHING, guidance={"sgbn": {}})
    with pytest.raises(ValueError, match="give one"):
        Du2CNN(None, encoder_input="rgb", encoder=TINY_ENCODER, matching=TINY_MATCHING, cost_head={"level": 1},
               disparity_scale=1.0)


def test_perfect_hints_beat_no_hints_on_hinted_pixels_after_a_short_training():
    from mestereo.data.procedural import render_scene

    scenes = [render_scene(s, 32, 64, min_disparity=2.0, max_disparity=14.0) for s in range(4)]
    # faint texture (a dim, flat scene): matching alone is hard, so what the hints add shows
    pair = torch.stack([0.5 + 0.05 * s["radiance"] for s in scenes])  # (4, 2, 3, H, W)
    gt = torch.stack([s["disparity"] for s in scenes])
    hints = torch.where(torch.rand(gt.shape) < 0.5, gt, torch.nan)  # perfect, half of the pixels
    hinted = torch.isfinite(hints)

    def trained(guided):
        torch.manual_seed(0)
        head = MatchingHead(8, max_disparity=16, features={"channels": (8, 8)}, guided=guided,
                            refinement={"iterations": 2, "radius": 2}, fine={"channels": 8})
        context = torch.zeros(4, 8, 8, 16)
        optimizer = torch.optim.Adam(head.parameters(), lr=3e-3)
        for _ in range(30):
            outs = head(pair[:, 0], pair[:, 1], context, hints if guided else None)
            loss = sum((o - gt.nan_to_num(0))[torch.isfinite(gt)].abs().mean() for o in outs)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        with torch.no_grad():
            out = head(pair[:, 0], pair[:, 1], context, hints if guided else None)[-1]
        return (out - gt)[hinted].abs().mean().item()

    guided, unguided = trained(True), trained(False)
    assert guided < 0.7 * unguided, (guided, unguided)


def test_training_adds_the_plain_soft_argmax_of_the_volume_first():
    head = MatchingHead(8, max_disparity=16, features={"channels": (8, 16)}, refinement={"iterations": 2})
    args = (torch.rand(1, 3, 16, 32), torch.rand(1, 3, 16, 32), torch.rand(1, 8, 4, 8))
    assert len(head.train()(*args)) == len(head.eval()(*args)) + 1
