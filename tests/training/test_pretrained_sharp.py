"""The shipped matching network (mestereo/weights/du2cnn_sharp.safetensors, backend=du2cnn_guided): it loads
into the architecture its JSON records, that JSON holds the run's chunks, and the backend keys act as documented."""

from __future__ import annotations

import pytest
import torch
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mestereo import DisparityFusion, StereoFusionPipeline
from mestereo.config import compose, config_dir
from mestereo.models.pretrained import pretrained_du2cnn, read_info, shipped
from mestereo.models.scaled import ScaledStereo
from mestereo.stereo import SGBMStereo

SHARP = shipped("du2cnn_sharp")


def test_the_name_finds_the_shipped_file_and_its_json_records_every_chunk():
    assert SHARP.is_file() and SHARP.stat().st_size < 20 * 2**20
    info = read_info(SHARP)
    assert info["du2cnn"]["matching"]["max_disparity"] == 96 and info["du2cnn"]["guidance"]
    chunks = info["chunks"]
    assert len(chunks) >= 2 and chunks[0]["start_step"] == 0
    assert all(c["command"].startswith("mestereo train ") and c["machine"]["cpu_count"] >= 1 for c in chunks)
    assert all(a["end_step"] == b["start_step"] for a, b in zip(chunks, chunks[1:]))
    assert chunks[-1]["end_step"] == info["trained_steps"]


def test_the_documented_command_composes_the_shipped_architecture():
    info = read_info(SHARP)
    with initialize_config_dir(str(config_dir()), version_base=None):
        cfg = hydra_compose("train_app", ["experiment=du2cnn_sharp"])
    assert OmegaConf.to_container(cfg.model.du2cnn, resolve=True) == info["du2cnn"]
    assert OmegaConf.to_container(compose(["model=du2cnn_sharp"]).model.du2cnn, resolve=True) == info["du2cnn"]


def test_it_runs_on_the_input_as_it_is_with_or_without_hints_and_scales_for_larger_disparities():
    net = pretrained_du2cnn("du2cnn_sharp")
    assert not isinstance(net, ScaledStereo) and net.hints and not net.training  # pixels: no rescaling
    assert not pretrained_du2cnn("du2cnn_sharp", hints=False).hints
    pair = torch.rand(1, 2, 3, 40, 72)
    with torch.inference_mode():
        assert torch.isfinite(net(pair)).all() and (net(pair) >= 0).all()
    wide = pretrained_du2cnn("du2cnn_sharp", max_disparity=192)  # beyond the 96 px volume: half the size
    assert isinstance(wide, ScaledStereo) and wide.scale == 0.5
    assert not isinstance(pretrained_du2cnn("du2cnn_sharp", max_disparity=64), ScaledStereo)
    auto = pretrained_du2cnn("du2cnn_sharp", max_disparity="auto")  # SGBM's range for each input's width
    assert isinstance(auto, ScaledStereo) and auto.reach == 96 and auto.scale == 1
    with torch.inference_mode():  # 72 px wide: SGBM's range is 16 px, in reach: the network as it is
        torch.testing.assert_close(auto(pair), net(pair))
    for bad in (-5, "wide", True):
        with pytest.raises(ValueError, match="max_disparity must be a positive number of pixels or 'auto'"):
            pretrained_du2cnn("du2cnn_sharp", max_disparity=bad)
    guided = compose(["backend=du2cnn_guided"]).backend
    assert guided.weights == "du2cnn_sharp" and guided.hints is True and guided.trust_hints == 2.0
    assert guided.holes == "background" and guided.holes_window == 31 and guided.max_disparity == "auto"
    assert guided.holes_neighbours == 3
    assert net.trust_hints is None and pretrained_du2cnn("du2cnn_sharp", trust_hints=3.0).trust_hints == 3.0
    assert net.holes is None and pretrained_du2cnn("du2cnn_sharp", holes="cap").holes == "cap"
    assert pretrained_du2cnn("du2cnn_sharp", holes="cap", holes_window=5).holes_window == 5


def test_the_right_view_from_the_hint_matcher_with_the_networks_hole_rule():
    net = pretrained_du2cnn("du2cnn_sharp", holes="background", holes_window=31, holes_neighbours=3,
                            right_view="sgbm")
    right = net.right_matcher
    assert isinstance(right, SGBMStereo) and right.num_disparities == 96  # the hint matcher's options
    assert (right.holes, right.holes_window, right.holes_neighbours) == ("background", 31, 3)
    assert set(net.state_dict()) == set(pretrained_du2cnn("du2cnn_sharp").state_dict())  # no new weights
    assert pretrained_du2cnn("du2cnn_sharp", right_view="sgbm").right_matcher.holes is None  # no rule, no fill
    assert not hasattr(pretrained_du2cnn("du2cnn_sharp"), "right_matcher")
    wide = pretrained_du2cnn("du2cnn_sharp", max_disparity=192, right_view="sgbm")
    # at the size the network runs at, so that its 96 px cover the images as the hints' do
    assert isinstance(wide.right_matcher, ScaledStereo) and wide.right_matcher.scale == wide.scale == 0.5
    assert isinstance(wide.right_matcher.net, SGBMStereo)
    pair = torch.rand(1, 2, 3, 40, 72)
    stack = torch.stack([pair * 0.5, pair], 1)
    with torch.inference_mode():
        got = StereoFusionPipeline(net, DisparityFusion()).per_exposure_right(stack)
        torch.testing.assert_close(got[:, 0], right.right_disparity(pair * 0.5), equal_nan=True)
    assert compose(["backend=du2cnn_guided"]).backend.right_view == "network"  # the preset's
    from_config = instantiate(compose(["backend=du2cnn_guided", "backend.right_view=sgbm"]).backend)
    assert from_config.right_matcher.net.holes == "background"  # wrapped as the network (max_disparity: auto)
    with pytest.raises(ValueError, match="right_view must be one of"):
        pretrained_du2cnn("du2cnn_sharp", right_view="left")
    with pytest.raises(ValueError, match="trained without guidance"):
        pretrained_du2cnn(right_view="sgbm")  # the compact network has no hint matcher
