"""The HDR half in the apps: infer and demo write the left view's radiance map, the overview shows it tone
mapped, the point cloud can carry it; checked against OpenCV's merges and the scene's known radiance."""

import contextlib
import io
from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from PIL import Image

from mestereo.apps import cli
from mestereo.apps.io import write_radiance, write_scene_pictures
from mestereo.config import compose, config_dir
from mestereo.data.pfm import read_pfm
from mestereo.errors import UserError
from mestereo.evaluation.scene import SceneResult, exposure_times, hdr_config, with_radiance
from mestereo.evaluation.visualize import rgb
from mestereo.hdr import (
    HDRMerge,
    ReinhardTonemap,
    calibrate_debevec,
    have_openexr,
    item,
    radiance_map,
    read_exr,
    read_hdr,
    save_radiance,
    tonemap_reinhard,
)

HEIGHT, WIDTH, SHIFT = 60, 96, 4
TIMES = (1 / 8, 1 / 2, 2.0)


def scene_radiance():
    """Linear radiance of a textured scene under a 6-stop ramp of light, 8 columns wider than the views."""
    rng = np.random.default_rng(0)
    texture = rng.random((HEIGHT, WIDTH + 2 * SHIFT, 3)) * 0.8 + 0.2
    return 0.25 * texture * np.exp2(np.linspace(-3, 3, WIDTH + 2 * SHIFT))[None, :, None]


def expose(radiance, seconds):
    """A gamma-2.2 camera's 8-bit image of ``radiance`` exposed for ``seconds``."""
    return np.round(255 * np.clip(radiance * seconds, 0, 1) ** (1 / 2.2)).astype(np.uint8)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """A calibrated StereoFolder scene with its exposure times in exposures.txt (not in name order)."""
    root = tmp_path_factory.mktemp("bracket")
    radiance = scene_radiance()
    for view, start in (("left", 0), ("right", SHIFT)):  # the right view sees the scene 4 px further on
        (root / view).mkdir()
        for k, seconds in enumerate(TIMES):
            Image.fromarray(expose(radiance[:, start : start + WIDTH], seconds)).save(root / view / f"{k}.png")
    (root / "exposures.txt").write_text("2.png 2\n0.png 1/8\n1.png 0.5\n")
    (root / "calib.txt").write_text("cam0=[100 0 48; 0 100 30; 0 0 1]\ndoffs=0\nbaseline=50\n")
    return root


def run_app(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(args))
    assert code == 0, err.getvalue()
    return out.getvalue()


@pytest.fixture(scope="module")
def inferred(capture, tmp_path_factory):
    out = tmp_path_factory.mktemp("infer")
    run_app("infer", f"data.root={capture}", f"hydra.run.dir={out}", "infer.ply_hdr_colors=true")
    return out


def read_radiance_cv(path):
    """A ``.hdr`` as OpenCV reads it: float32 RGB ``(H, W, 3)``."""
    image = cv2.imread(str(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_COLOR)
    assert image is not None and image.dtype == np.float32
    return image[..., ::-1]


def opencv_debevec(capture, times):
    """OpenCV's radiance (RGB) of the left bracket: its own calibration and merge with ``times``."""
    images = [cv2.imread(str(capture / "left" / f"{k}.png")) for k in range(len(TIMES))]
    response = cv2.createCalibrateDebevec(70, 10.0, False).process(images, np.float32(TIMES))
    return cv2.createMergeDebevec().process(images, np.float32(times), response)[..., ::-1]


def log_spread(radiance, truth):
    """95th percentile of ``|log(radiance / truth)|`` once each channel's scale is removed (a radiance map
    is known up to one)."""
    ratio = radiance / truth
    return np.percentile(np.abs(np.log(ratio / np.median(ratio, axis=(0, 1)))), 95)


def test_infer_writes_the_radiance_that_opencv_merges(capture, inferred):
    ours = read_radiance_cv(inferred / "fused_radiance.hdr")
    assert ours.shape == (HEIGHT, WIDTH, 3)
    reference = opencv_debevec(capture, TIMES)
    ratio = ours / reference
    scale = np.median(ratio, axis=(0, 1))
    # OpenCV's float32 solve sits up to 0.05 off its anchor g(128) = 0: a near-constant factor per channel
    assert np.all(np.abs(np.log(scale)) < 0.05), scale
    assert np.percentile(np.abs(ratio / scale - 1), 99) < 0.03  # RGBE keeps 8 bits of the largest channel


def test_infer_radiance_has_the_scene_radiance_ratios(capture, inferred):
    truth = scene_radiance()[:, :WIDTH]
    ours = read_radiance_cv(inferred / "fused_radiance.hdr")
    assert log_spread(ours, truth) < 0.05
    # the light spans 6 stops across the view: so does the radiance map, to a tenth of a stop
    stops = np.log2(ours[:, -8:].mean() / ours[:, :8].mean())
    assert abs(stops - np.log2(truth[:, -8:].mean() / truth[:, :8].mean())) < 0.1
    # ignoring exposures.txt (equal times) would be far off: the check can fail
    assert log_spread(opencv_debevec(capture, (1.0, 1.0, 1.0)), truth) > 0.5


def test_infer_writes_exr_and_a_tone_mapped_png(inferred):
    radiance = read_radiance_cv(inferred / "fused_radiance.hdr")
    png = np.asarray(Image.open(inferred / "fused_radiance.png"))
    assert png.shape == (HEIGHT, WIDTH, 3) and png.dtype == np.uint8 and png.std() > 10
    if not have_openexr():
        assert not (inferred / "fused_radiance.exr").exists()
        return
    exr = read_exr(inferred / "fused_radiance.exr").permute(1, 2, 0).numpy()
    # half floats keep 11 bits, RGBE 8 bits of the pixel's largest channel
    error = np.abs(exr - radiance).max(axis=-1) / radiance.max(axis=-1)
    assert error.max() < 1 / 64


def test_point_cloud_carries_the_radiance(inferred):
    data = (inferred / "point_cloud.ply").read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header, body = data[:end].decode("ascii").splitlines(), data[end:]
    assert header[-4:-1] == ["property float hdr_red", "property float hdr_green", "property float hdr_blue"]
    depth, confidence = read_pfm(inferred / "depth.pfm"), read_pfm(inferred / "fused_confidence.pfm")
    # a point wherever the depth is valid and the fusion is confident (infer.min_confidence, 0.5)
    known = np.isfinite(depth) & (depth > 0) & (confidence >= 0.5)
    table = np.frombuffer(body, dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3), ("hdr", "<f4", 3)])
    assert len(table) == known.sum() > 0.5 * known.size
    radiance = read_radiance_cv(inferred / "fused_radiance.hdr")[known]  # row-major, as the vertices
    error = np.abs(table["hdr"] - radiance).max(axis=-1) / radiance.max(axis=-1)
    assert error.max() <= 1 / 128 + 1e-6  # the PLY holds float32, the .hdr its RGBE rounding


def test_no_times_no_radiance_and_no_hdr_properties(capture, tmp_path):
    scene = tmp_path / "scene"
    for view in ("left", "right"):
        (scene / view).mkdir(parents=True)
        for k in range(2):
            (scene / view / f"{k}.png").write_bytes((capture / view / f"{k}.png").read_bytes())
    (scene / "calib.txt").write_bytes((capture / "calib.txt").read_bytes())
    run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}", "infer.ply_hdr_colors=true")
    assert not list((tmp_path / "out").glob("fused_radiance.*"))
    assert b"hdr_red" not in (tmp_path / "out" / "point_cloud.ply").read_bytes()[:400]


def test_a_bad_exposures_txt_is_one_line(capture, tmp_path):
    scene = tmp_path / "scene"
    scene.mkdir()
    for name in ("left", "right", "calib.txt"):
        (scene / name).symlink_to(capture / name)
    (scene / "exposures.txt").write_text("0.png 1/8\n1.png fast\n2.png 2\n")
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = cli.main(["infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}"])
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1 and "exposures.txt:2: not an exposure time: '1.png fast'" in lines[0]


def result_of(left, times=None, evs=None, radiance=None):
    n, _, h, w = left.shape
    return SceneResult(name="s", left=left, disparities=torch.rand(n, 1, h, w) * 4, weights=torch.rand(n, 1, h, w),
                       fused=torch.rand(1, h, w) * 4, fused_image=torch.rand(3, h, w), gt=None, calib=None, evs=evs,
                       times=times, radiance=radiance)


def contains(picture, tile):
    """Where ``tile`` ``(h, w, 3)`` appears exactly in ``picture``: a list of ``(y, x)``."""
    windows = np.lib.stride_tricks.sliding_window_view(picture, tile.shape)[..., 0, :, :, :]
    return [tuple(p) for p in np.argwhere((windows == tile).all(axis=(-3, -2, -1)))]


def test_overview_shows_the_tone_mapped_radiance_beside_mertens(tmp_path):
    left = torch.rand(2, 3, 48, 64)
    radiance = torch.rand(3, 48, 64) * 50
    result = result_of(left, radiance=radiance)
    write_scene_pictures(tmp_path / "with", result)
    write_scene_pictures(tmp_path / "without", result_of(left))
    # the tiles' bottom rows: their titles cover the top-left corner
    tone = rgb(tonemap_reinhard(radiance[None])[0])[-16:]
    mertens = rgb(result.fused_image)[-16:]
    overview = np.asarray(Image.open(tmp_path / "with" / "overview.png"))
    (tone_y, tone_x), (mertens_y, mertens_x) = contains(overview, tone)[0], contains(overview, mertens)[0]
    assert tone_y == mertens_y and tone_x > mertens_x  # the same row, right of the Mertens fusion
    assert not contains(np.asarray(Image.open(tmp_path / "without" / "overview.png")), tone)


def test_exposure_times_of_an_item():
    assert exposure_times({"times": [0.5, 2.0]}, 2).tolist() == [0.5, 2.0]
    assert exposure_times({"evs": [-2.0, 0.0]}, 2).tolist() == [0.25, 1.0]  # 2^EV seconds
    assert exposure_times({"evs": [0.0]}, 2) is None and exposure_times({}, 2) is None
    with pytest.raises(UserError, match="scene x: 1 exposure times for 2 exposures"):
        exposure_times({"name": "x", "times": [1.0]}, 2)
    with pytest.raises(UserError, match="exposure times must be positive"):
        exposure_times({"name": "x", "times": [1.0, 0.0]}, 2)
    with pytest.raises(UserError, match="scene x: all 3 exposure times are 0.004 s"):
        exposure_times({"name": "x", "times": [0.004] * 3}, 3)
    assert exposure_times({"times": [0.004]}, 1).tolist() == [0.004]  # one exposure: nothing to compare


def test_times_that_contradict_the_brightness_are_warned_of(caplog):
    from mestereo.evaluation.scene import warn_if_times_contradict_brightness

    images = torch.stack([torch.full((3, 4, 4), v) for v in (0.1, 0.4, 0.9)])
    assert not warn_if_times_contradict_brightness(images, torch.tensor([0.01, 0.1, 1.0]), "a")
    # in any order, as long as the longer time has the brighter image
    assert not warn_if_times_contradict_brightness(images[[2, 0, 1]], torch.tensor([1.0, 0.01, 0.1]), "a")
    assert not caplog.records
    assert warn_if_times_contradict_brightness(images, torch.tensor([1.0, 0.1, 0.01]), "reversed")
    assert "scene reversed: the exposure times [1.0, 0.1, 0.01] do not follow" in caplog.text


def bracket():
    """The test scene's left bracket ``(N, 3, H, W)`` in [0, 1], and as OpenCV takes it (BGR uint8)."""
    images = [expose(scene_radiance()[:, :WIDTH], t) for t in TIMES]
    return torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).float() / 255, [i[..., ::-1].copy() for i in images]


@pytest.mark.parametrize("method", ["debevec", "robertson"])
def test_with_radiance_merges_as_the_config_says(method):
    left, images = bracket()
    hdr = OmegaConf.load(config_dir() / "hdr" / f"{method}.yaml")
    radiance = with_radiance(result_of(left, times=torch.tensor(TIMES, dtype=torch.float64)), hdr).radiance
    levels = torch.round(left * 255).to(torch.uint8)
    response = calibrate_debevec(levels, torch.tensor(TIMES), 70, 10.0).numpy()[:, None, ::-1].astype(np.float32)
    merge = cv2.createMergeDebevec() if method == "debevec" else cv2.createMergeRobertson()
    reference = torch.from_numpy(merge.process(images, np.float32(TIMES), response.copy())[..., ::-1].copy())
    error = (radiance.permute(1, 2, 0) - reference).abs() / reference.abs().clamp_min(1e-6)
    assert torch.quantile(error.flatten(), 0.99) < 1e-3


def test_with_radiance_needs_times_and_several_exposures():
    left, _ = bracket()
    hdr = hdr_config(compose([], "demo"))
    assert with_radiance(result_of(left), hdr).radiance is None  # no times
    assert with_radiance(result_of(left[:1], times=torch.ones(1, dtype=torch.float64)), hdr).radiance is None


def test_the_hdr_config_group():
    infer = compose(["hdr=robertson"], "infer")
    assert infer.hdr.merge.method == "robertson" and infer.infer.ply_hdr_colors is False
    assert compose([], "infer").hdr.merge.method == "debevec"
    assert hdr_config(compose(["+hdr=robertson"], "demo")).merge.method == "robertson"
    assert hdr_config(compose([], "demo")).merge.method == "debevec"  # without the group: Debevec's defaults


def test_exr_asked_for_without_the_package_is_a_user_error(tmp_path, monkeypatch):
    from mestereo.apps.io import write_radiance
    from mestereo.hdr import exr

    def missing():
        raise ImportError(exr.MISSING)

    monkeypatch.setattr(exr, "_openexr", missing)
    result = result_of(torch.rand(2, 3, 4, 6), radiance=torch.rand(3, 4, 6))
    with pytest.raises(UserError, match=r'hdr.exr=true: .*pip install "mestereo\[hdr\]"'):
        write_radiance(tmp_path, result, exr=True)
    assert [p.name for p in write_radiance(tmp_path, result)] == ["fused_radiance.hdr", "fused_radiance.png"]


def reinhard_srgb_by_hand(radiance, key):
    """Reinhard's global operator (white = the brightest) and the sRGB encoding, in numpy: ``(3, H, W)``."""
    lum = 0.2126 * radiance[0] + 0.7152 * radiance[1] + 0.0722 * radiance[2]
    scaled = key * lum / np.exp(np.mean(np.log(lum + 1e-6)))
    display = scaled * (1 + scaled / scaled.max() ** 2) / (1 + scaled)
    linear = np.clip(radiance * display / lum, 0, 1)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def test_the_preview_png_follows_the_tone_mapping(tmp_path):
    radiance = torch.from_numpy(scene_radiance()[:, :WIDTH].transpose(2, 0, 1).copy()).float()
    save_radiance(tmp_path / "default", radiance, exr=False)
    save_radiance(tmp_path / "key09", radiance, exr=False, tonemap=ReinhardTonemap(key=0.9))
    default, key09 = (np.asarray(Image.open(tmp_path / d / "fused_radiance.png")).astype(int)
                      for d in ("default", "key09"))
    for png, key in ((default, 0.18), (key09, 0.9)):
        expect = np.round(255 * reinhard_srgb_by_hand(radiance.double().numpy(), key)).transpose(1, 2, 0)
        assert np.abs(png - expect).max() <= 1
    assert key09.mean() > default.mean() + 30  # a higher key, a brighter preview


def test_with_radiance_takes_the_tone_mapping_from_the_config():
    left, _ = bracket()
    times = torch.tensor(TIMES, dtype=torch.float64)
    hdr = compose(["hdr.tonemap.key=0.9", "hdr.tonemap.white=4.0"], "infer").hdr
    tonemap = with_radiance(result_of(left, times=times), hdr).tonemap
    assert isinstance(tonemap, ReinhardTonemap) and (tonemap.key, tonemap.white) == (0.9, 4.0)
    assert with_radiance(result_of(left, times=times), hdr_config(compose([], "demo"))).tonemap.key == 0.18
    bad = compose(["hdr.tonemap.key=0"], "infer").hdr
    with pytest.raises(UserError, match=r"^hdr: key, delta and white must be > 0, got key=0"):
        with_radiance(result_of(left, times=times), bad)


def test_the_learnable_config_builds_a_learnable_merge(monkeypatch):
    built = []

    class Recorded(HDRMerge):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            built.append(self)

    monkeypatch.setattr(item, "HDRMerge", Recorded)
    left, images = bracket()
    hdr = OmegaConf.load(config_dir() / "hdr" / "learnable.yaml")
    radiance = with_radiance(result_of(left, times=torch.tensor(TIMES, dtype=torch.float64)), hdr).radiance
    assert [(m.method, m.learnable, [n for n, _ in m.named_parameters()]) for m in built] == [
        ("debevec", True, ["raw"])]
    # nothing trains it in the apps: the response recovered from the bracket, merged as OpenCV's Debevec does
    levels = torch.round(left * 255).to(torch.uint8)
    response = calibrate_debevec(levels, torch.tensor(TIMES), 70, 10.0).numpy()[:, None, ::-1].astype(np.float32)
    reference = cv2.createMergeDebevec().process(images, np.float32(TIMES), response.copy())[..., ::-1]
    error = np.abs(radiance.permute(1, 2, 0).numpy() - reference) / np.abs(reference).clip(1e-6)
    assert np.percentile(error, 99) < 1e-3


def test_a_learnable_radiance_map_makes_the_response_increasing():
    left, images = bracket()
    levels = torch.round(left * 255).to(torch.uint8)
    response = calibrate_debevec(levels, torch.tensor(TIMES), 70, 10.0).double()
    response[150:170] = response[150]  # flat: steps of 0 in log
    fixed, _ = radiance_map(left, TIMES, response.float())
    learned, _ = radiance_map(left, TIMES, response.float(), learnable=True)
    # by hand: every log step raised to 1e-4, level 128 kept
    log_g = np.log(response.numpy())
    steps = np.maximum(np.diff(log_g, axis=0), 1e-4)
    g = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    increasing = np.exp(g - g[128] + log_g[128]).astype(np.float32)
    for radiance, curve in ((learned, increasing), (fixed, response.numpy().astype(np.float32))):
        reference = cv2.createMergeDebevec().process(images, np.float32(TIMES), curve[:, None, ::-1].copy())[..., ::-1]
        error = np.abs(radiance.permute(1, 2, 0).numpy() - reference) / np.abs(reference).clip(1e-6)
        assert np.percentile(error, 99) < 1e-3
    assert ((learned - fixed).abs() / fixed).max() > 1e-3  # the flat stretch made a difference


def test_write_radiance_and_the_overview_use_the_results_tone_mapping(tmp_path):
    left, _ = bracket()
    radiance = torch.from_numpy(scene_radiance()[:, :WIDTH].transpose(2, 0, 1).copy()).float()
    result = replace(result_of(left[:2], radiance=radiance), tonemap=ReinhardTonemap(key=0.9))
    write_radiance(tmp_path, result, exr=False)
    png = np.asarray(Image.open(tmp_path / "fused_radiance.png")).astype(int)
    expect = np.round(255 * reinhard_srgb_by_hand(radiance.double().numpy(), 0.9)).transpose(1, 2, 0)
    assert np.abs(png - expect).max() <= 1
    write_scene_pictures(tmp_path, result)
    overview = np.asarray(Image.open(tmp_path / "overview.png"))
    assert contains(overview, rgb(result.tonemap(radiance[None])[0])[-16:])  # the tile's bottom rows
    assert not contains(overview, rgb(tonemap_reinhard(radiance[None])[0])[-16:])  # not the default key's


def test_hdr_tonemap_key_changes_the_infer_preview(capture, inferred, tmp_path):
    run_app("infer", f"data.root={capture}", f"hydra.run.dir={tmp_path}", "hdr.tonemap.key=0.9")
    default, key09 = (np.asarray(Image.open(d / "fused_radiance.png")).astype(int) for d in (inferred, tmp_path))
    radiance = read_hdr(tmp_path / "fused_radiance.hdr").double().numpy()
    expect = np.round(255 * reinhard_srgb_by_hand(radiance, 0.9)).transpose(1, 2, 0)
    assert np.percentile(np.abs(key09 - expect), 99) <= 2  # the .hdr holds the radiance to 8 bits
    assert key09.mean() > default.mean() + 30
