"""Tiled matching: the same map where it must be, bounded windows, and the estimate that guards infer."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from skimage import data
from torch import nn

from mestereo import DisparityFusion, StereoFusionPipeline
from mestereo.apps.tiling import TiledStereo, fit_to_memory, peak_bytes, tiled_core
from mestereo.errors import UserError
from mestereo.stereo import SGBMStereo


class Pointwise(nn.Module):
    """A backend whose disparity at a pixel depends on that pixel only (and records its window sizes)."""

    def __init__(self) -> None:
        super().__init__()
        self.windows: list[tuple[int, int]] = []

    def forward(self, pair):
        self.windows.append(tuple(pair.shape[-2:]))
        return 3 * pair[:, 0].mean(1, keepdim=True) + pair[:, 1, :1] ** 2


class Shift(nn.Module):
    """A backend that needs ``d`` pixels to the left: the right view's value ``d`` columns left, NaN where the
    window has none (a matcher that cannot see a pixel's match)."""

    def __init__(self, d: int) -> None:
        super().__init__()
        self.d = d

    def forward(self, pair):
        right = pair[:, 1, :1]
        out = torch.full_like(right, float("nan"))
        out[..., self.d:] = right[..., : right.shape[-1] - self.d]
        return out


@pytest.mark.parametrize(("core", "overlap", "strips"), [((16, 16), 5, False), ((13, 40), 0, False),
                                                         ((7, 999), 3, True), ((64, 64), 8, False)])
def test_a_pointwise_backend_gives_exactly_the_untiled_map(core, overlap, strips):
    torch.manual_seed(0)
    pair = torch.rand(2, 2, 3, 45, 61)
    backend = Pointwise()
    tiled = TiledStereo(backend, core, overlap, strips=strips)(pair)
    assert torch.equal(tiled, Pointwise()(pair))
    limit_h, limit_w = core[0] + 2 * overlap, (61 if strips else core[1] + 2 * overlap)
    assert all(h <= limit_h and w <= limit_w for h, w in backend.windows)
    assert len(backend.windows) > 1 or max(core) >= 61


def test_an_overlap_of_the_largest_disparity_lets_every_core_pixel_see_its_match():
    torch.manual_seed(1)
    pair = torch.rand(1, 2, 3, 30, 80)
    full = Shift(6)(pair)
    tiled = TiledStereo(Shift(6), (30, 20), overlap=6)(pair)
    # the leftmost 6 columns have no match in the image itself; everywhere else the tiles agree with it
    assert torch.equal(tiled[..., 6:], full[..., 6:]) and tiled[..., :6].isnan().all()
    short = TiledStereo(Shift(6), (30, 20), overlap=2)(pair)
    assert not torch.equal(short[..., 6:].nan_to_num(-1), full[..., 6:].nan_to_num(-1))


@pytest.mark.parametrize("holes", [None, "background"])
def test_sgbm_strips_match_the_whole_image_away_from_the_seams(holes):
    left, right, _ = data.stereo_motorcycle()
    pair = torch.stack([torch.from_numpy(left), torch.from_numpy(right)]).permute(0, 3, 1, 2).float().div(255)[None]
    pair = pair[..., :300, :]
    sgbm = SGBMStereo(num_disparities=96, holes=holes)  # the fill's 31 rows fit inside the strips' overlap
    full = sgbm(pair)
    assert full.isnan().any() == (holes is None)
    overlap, core = 64, 100
    tiled = TiledStereo(sgbm, (core, 741), overlap, strips=True)(pair)
    same = (tiled == full) | (tiled.isnan() & full.isnan())
    rows = torch.arange(300)
    far = torch.stack([(rows - seam).abs() for seam in range(core, 300, core)]).min(0).values >= overlap
    # SGBM's vertical paths cross the whole image, so a few pixels far from a seam still change; the fill carries
    # such a change along its row's holes, so a few more differ there (within 1 px as often, below)
    assert same[..., far, :].float().mean() > (0.98 if holes is None else 0.97)
    close = ((tiled - full).abs() <= 1) | (tiled.isnan() & full.isnan())
    assert close[..., far, :].float().mean() > 0.995
    assert same.float().mean() < 1  # the strips did change something: the test compares two real runs


def test_the_core_keeps_each_window_within_the_limit():
    h, w = tiled_core(2e5, 1500, 20, strips=True)
    assert w == 1500 and (h + 40) * 1500 <= 2e5
    h, w = tiled_core(2e5, 1500, 20, strips=False)
    assert h == w and (h + 40) ** 2 <= 2e5


def test_the_estimate_grows_with_pixels_and_exposures():
    assert peak_bytes(2000, 3000, 3, "du2cnn") == pytest.approx(4 * peak_bytes(1000, 1500, 3, "du2cnn"))
    assert peak_bytes(1000, 1500, 6, "sgbm") == pytest.approx(2 * peak_bytes(1000, 1500, 3, "sgbm"))
    assert peak_bytes(10, 10, 1, "some_backend") == peak_bytes(10, 10, 1, "du2cnn")


def test_fit_to_memory_refuses_with_the_estimate_or_tiles():
    pipeline = StereoFusionPipeline(Pointwise(), DisparityFusion()).eval()
    item = {"stereo": torch.rand(3, 2, 3, 1000, 1500), "name": "big"}
    settings = OmegaConf.create({"max_megapixels": 1.0, "tile": False, "tile_overlap": 32})
    with pytest.raises(UserError, match=r"scene big: 1500x1000 images \(1.5 Mpx, 3 exposures\) need about 1.5 GB"):
        fit_to_memory(pipeline, item, settings, "du2cnn")
    settings.tile = True
    tiled = fit_to_memory(pipeline, item, settings, "du2cnn")
    assert isinstance(tiled.backend, TiledStereo) and tiled.fusion is pipeline.fusion
    assert (tiled.backend.core[0] + 64) ** 2 <= 1e6
    settings.max_megapixels = 2.0
    assert fit_to_memory(pipeline, item, settings, "du2cnn") is pipeline



def test_every_sgbm_preset_gets_sgbms_estimate():
    item = {"stereo": torch.rand(3, 2, 3, 1000, 1500), "name": "big"}
    settings = OmegaConf.create({"max_megapixels": 1.0, "tile": False})
    pipeline = StereoFusionPipeline(SGBMStereo(holes="background"), DisparityFusion()).eval()
    # 265 bytes per pixel and exposure (SGBM's), not the network's 329 that an unknown name falls back to
    with pytest.raises(UserError, match=r"need about 1.2 GB with backend=sgbm_filled"):
        fit_to_memory(pipeline, item, settings, "sgbm_filled")

def test_a_scaled_network_is_scaled_from_the_whole_image_then_tiled():
    from mestereo.models.scaled import ScaledStereo

    inner = Pointwise()
    pipeline = StereoFusionPipeline(ScaledStereo(inner, reach=96), DisparityFusion()).eval()
    item = {"stereo": torch.rand(1, 2, 3, 600, 1536), "name": "wide"}  # SGBM's range for 1536 px: 192, half size
    settings = OmegaConf.create({"max_megapixels": 0.2, "tile": True, "tile_overlap": 32})
    tiled = fit_to_memory(pipeline, item, settings, "du2cnn_guided")
    assert isinstance(tiled.backend, ScaledStereo) and isinstance(tiled.backend.net, TiledStereo)
    assert tiled.backend.reach == 96 and tiled.backend.net.backend is inner
    with torch.no_grad():
        tiled.backend(item["stereo"][:1])
    assert all(h <= 300 and w <= 768 for h, w in inner.windows) and len(inner.windows) > 1  # tiles of the half size


def test_tiled_stereo_checks_its_arguments():
    with pytest.raises(TypeError, match="backend"):
        TiledStereo(None, (8, 8), 2)
    with pytest.raises(ValueError, match="overlap"):
        TiledStereo(Pointwise(), (8, 8), -1)
    with pytest.raises(ValueError, match="core"):
        TiledStereo(Pointwise(), (0, 8), 2)


def test_the_guided_network_is_estimated_with_its_own_measured_footprint():
    # the matching network runs at the input's size: its estimate is its own, above the compact network's
    assert peak_bytes(1000, 1500, 3, "du2cnn_guided") == pytest.approx(529.0 * 1000 * 1500 * 3)
    assert peak_bytes(1000, 1500, 3, "du2cnn_guided") > peak_bytes(1000, 1500, 3, "du2cnn")


def test_a_backends_right_matcher_is_tiled_in_strips_too():
    backend = Pointwise()
    backend.right_matcher = SGBMStereo(holes="background")
    pipeline = StereoFusionPipeline(backend, DisparityFusion()).eval()
    item = {"stereo": torch.rand(3, 2, 3, 1000, 1500), "name": "big"}
    settings = OmegaConf.create({"max_megapixels": 1.0, "tile": True, "tile_overlap": 32})
    tiled = fit_to_memory(pipeline, item, settings, "du2cnn_guided").backend
    right = tiled.right_matcher
    assert isinstance(right, TiledStereo) and right.strips and right.backend is backend.right_matcher
    assert right.core[1] == 1500 and (right.core[0] + 2 * 64) * 1500 <= 1e6


def test_a_limit_below_the_smallest_window_is_refused_not_exceeded():
    # a 16 px core and 160 px of overlap on each side: 336 x 336 px; a limit below it gave windows above it,
    # dozens of them per pass, without a word
    item = {"stereo": torch.rand(1, 2, 3, 400, 600), "name": "s"}
    pipeline = StereoFusionPipeline(Pointwise(), DisparityFusion()).eval()
    settings = OmegaConf.create({"max_megapixels": 0.1, "tile": True, "tile_overlap": 160})
    with pytest.raises(UserError, match=r"infer.max_megapixels=0.1 is below the smallest window .* \(0.113 Mpx.*"
                                        r"at least 0.113 or lower infer.tile_overlap"):
        fit_to_memory(pipeline, item, settings, "du2cnn")
    settings.max_megapixels = 0.113
    assert isinstance(fit_to_memory(pipeline, item, settings, "du2cnn").backend, TiledStereo)
    # SGBM's strips run full width with 64 rows of overlap: 144 rows x 600 px
    sgbm = StereoFusionPipeline(SGBMStereo(), DisparityFusion()).eval()
    settings.max_megapixels = 0.08
    with pytest.raises(UserError, match=r"\(0.0864 Mpx: a 16 px core and its overlap of 64 rows\)"):
        fit_to_memory(sgbm, item, settings, "sgbm")
