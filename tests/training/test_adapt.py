"""Test-time adaptation: the photometric loss, the proxy labels, and a backend adapted towards the true shift."""

import pytest
import torch
from torch import nn

from mestereo.evaluation.adapt import adapt_backend
from mestereo.geometry.warp import warp_right_to_left
from mestereo.losses import photometric_loss


class Shift(nn.Module):
    """One parameter: a constant disparity."""

    def __init__(self, d=1.0):
        super().__init__()
        self.d = nn.Parameter(torch.tensor(d))

    def forward(self, pair):
        return self.d.expand(pair.shape[0], 1, *pair.shape[-2:])


class Fixed(nn.Module):
    """A proxy matcher that answers one disparity map, NaN where it is unsure."""

    def __init__(self, value, known):
        super().__init__()
        self.value, self.known = value, known

    def forward(self, pair):
        out = torch.full((pair.shape[0], 1, *pair.shape[-2:]), self.value)
        return torch.where(self.known, out, torch.nan)


def _stack(shift=3):
    x = torch.arange(48.0)
    right = (0.5 + 0.4 * torch.sin(x / 4)).expand(1, 2, 1, 3, 16, 48)
    return torch.cat([torch.roll(right, shift, dims=-1), right], dim=2)


def test_warp_by_hand_and_photometric_loss_is_zero_at_the_true_shift():
    right = torch.arange(6.0).view(1, 1, 1, 6)
    warped, inside = warp_right_to_left(right, torch.full((1, 1, 1, 6), 1.5))
    torch.testing.assert_close(warped[inside], torch.tensor([0.5, 1.5, 2.5, 3.5]))
    stack = _stack()
    left, r = stack[0, 0, 0][None], stack[0, 0, 1][None]
    at_truth = photometric_loss(left, r, torch.full((1, 1, 16, 48), 3.0))
    assert float(at_truth) < 2e-3  # only SSIM windows that reach the roll's wrapped columns differ
    assert float(photometric_loss(left, r, torch.full((1, 1, 16, 48), 1.0))) > 20 * float(at_truth)


def test_photometric_adaptation_finds_the_shift_and_leaves_the_original():
    net = Shift(1.0)
    adapted = adapt_backend(net, _stack(), steps=100, lr=0.05, proxy=0.0, progress=False)
    assert adapted.d.item() == pytest.approx(3.0, abs=0.1)
    assert net.d.item() == 1.0 and net.d.grad is None


def test_proxy_labels_pull_towards_the_matcher_where_it_is_sure():
    known = torch.zeros(1, 1, 16, 48, dtype=torch.bool)
    known[..., :4, :] = True
    adapted = adapt_backend(Shift(1.0), _stack(), steps=150, lr=0.05, photometric=0.0,
                            matcher=Fixed(5.0, known), progress=False)
    assert adapted.d.item() == pytest.approx(5.0, abs=0.1)


def test_bad_arguments():
    with pytest.raises(ValueError, match="steps must be a positive integer"):
        adapt_backend(Shift(), _stack(), steps=0)
    with pytest.raises(ValueError, match="no trainable parameters"):
        adapt_backend(nn.Identity(), _stack(), steps=1, proxy=0.0)
    with pytest.raises(ValueError, match="stack must have shape"):
        adapt_backend(Shift(), torch.rand(1, 2, 3, 8, 8), steps=1)


def test_the_apps_adapt_the_backend_only_when_asked():
    from mestereo import DisparityFusion
    from mestereo.evaluation.scene import adapted, run_scene
    from mestereo.pipeline import StereoFusionPipeline

    pipeline = StereoFusionPipeline(Shift(1.0), DisparityFusion()).eval()
    stack = _stack()[0]
    assert adapted(pipeline, stack[None], {"enabled": False}) is pipeline
    item = {"stereo": stack, "name": "sines"}
    options = {"enabled": True, "steps": 100, "lr": 0.05, "proxy": 0.0}
    result = run_scene(pipeline, torch.nn.Identity(), item, adapt=options)
    assert float(result.fused[0, 8, 24]) == pytest.approx(3.0, abs=0.1)
    assert pipeline.backend.d.item() == 1.0
