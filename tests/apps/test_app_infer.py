import re

import numpy as np
import pytest
from app_helpers import BASELINE, QUARTER_DOFFS, SHRINK, run_app, write_exposure_folder
from skimage import io as skio

from mestereo.data.pfm import read_pfm

SIZE = (125, 185)


@pytest.fixture(scope="module")
def inferred(exposures, tmp_path_factory):
    out = tmp_path_factory.mktemp("infer")
    run = run_app("infer", f"data.root={exposures}", f"hydra.run.dir={out}")
    assert run.code == 0, run.err
    return out, run


def ply_header(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    return data[:end].decode("ascii").splitlines(), data[end:]


def test_infer_writes_the_rgbd_outputs(inferred):
    out, run = inferred
    for k in (1, 2, 3):
        assert skio.imread(out / f"exp{k}_disparity.png").shape == (*SIZE, 3)
        assert skio.imread(out / f"exp{k}_weight.png").shape == (*SIZE, 3)
    for name in ("fused_disparity.png", "fused_image.png", "overview.png"):
        assert skio.imread(out / name).ndim == 3
    assert not list(out.glob("fused_radiance.*"))  # no exposure times (EXIF, exposures.txt): no radiance map
    assert f"wrote {out}" in run.out


def test_depth_is_baseline_times_focal_over_disparity_plus_doffs(inferred):
    out, _ = inferred
    disparity, depth = read_pfm(out / "fused_disparity.pfm"), read_pfm(out / "depth.pfm")
    assert disparity.shape == depth.shape == SIZE
    known = np.isfinite(disparity)
    assert known.mean() > 0.5
    focal, doffs = 3979.911 / 4 / SHRINK, QUARTER_DOFFS / SHRINK
    np.testing.assert_allclose(depth[known], BASELINE * focal / (disparity[known] + doffs), rtol=1e-5)
    assert np.isinf(depth[~known]).all()  # holes stay unknown


def test_confidence_map_beside_the_fused_disparity(inferred):
    out, _ = inferred
    confidence, disparity = read_pfm(out / "fused_confidence.pfm"), read_pfm(out / "fused_disparity.pfm")
    assert confidence.shape == SIZE and np.isfinite(confidence).all()
    assert (confidence >= 0).all() and (confidence <= 1).all() and 0 < (confidence >= 0.5).mean() < 1
    assert np.isfinite(disparity).all()  # the default fusion fills what no exposure matched
    picture = skio.imread(out / "fused_confidence.png")
    assert picture.shape == (*SIZE, 3)
    np.testing.assert_array_equal(picture[..., 0], np.round(confidence * 255).astype(np.uint8))


def test_point_cloud_has_one_coloured_vertex_per_confident_pixel(inferred):
    out, _ = inferred
    header, payload = ply_header(out / "point_cloud.ply")
    confident = read_pfm(out / "fused_confidence.pfm") >= 0.5  # infer.min_confidence's default
    count = int((np.isfinite(read_pfm(out / "fused_disparity.pfm")) & confident).sum())
    assert header[:3] == ["ply", "format binary_little_endian 1.0", f"element vertex {count}"]
    properties = [("float", "x"), ("float", "y"), ("float", "z"), ("uchar", "red"), ("uchar", "green"),
                  ("uchar", "blue")]
    assert header[3:9] == [f"property {t} {n}" for t, n in properties]
    assert len(payload) == count * (3 * 4 + 3)
    z = np.frombuffer(payload, dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3)])["xyz"][:, 2]
    assert np.isfinite(z).all() and (z > 0).all()


@pytest.mark.parametrize("value", ["1.5", "-0.1", "true"])
def test_min_confidence_out_of_range_is_a_user_error(exposures, tmp_path, value):
    run = run_app("infer", f"data.root={exposures}", f"infer.min_confidence={value}", f"hydra.run.dir={tmp_path}")
    assert run.code == 2 and "infer.min_confidence" in run.err


def test_explicit_lists_of_images_and_calib(exposures, tmp_path):
    left, right = sorted((exposures / "left").iterdir()), sorted((exposures / "right").iterdir())
    run = run_app("infer", "data.root=null", f"data.dataset.left=[{','.join(map(str, left))}]",
                  f"data.dataset.right=[{','.join(map(str, right))}]",
                  f"data.dataset.calib={exposures / 'calib.txt'}", f"hydra.run.dir={tmp_path}")
    assert run.code == 0, run.err
    assert read_pfm(tmp_path / "depth.pfm").shape == SIZE
    names = [p.name for p in sorted(tmp_path.glob("exp*_disparity.png"))]
    assert names == [f"exp{k}_disparity.png" for k in (1, 2, 3)]


def test_without_calibration_no_depth_but_says_so(tmp_path):
    scene = write_exposure_folder(tmp_path / "plain", evs=(-1.0, 1.0), calib=False)
    run = run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}")
    assert run.code == 0, run.err
    assert read_pfm(tmp_path / "out" / "fused_disparity.pfm").shape == SIZE
    assert not any((tmp_path / "out" / name).exists() for name in ("depth.pfm", "point_cloud.ply"))
    assert "no calibration" in run.out


def test_a_folder_of_scenes_gives_one_folder_each(tmp_path):
    for name in ("a", "b"):
        write_exposure_folder(tmp_path / "captures" / name, evs=(0.0, 1.0), calib=False)
    run = run_app("infer", f"data.root={tmp_path / 'captures'}", f"hydra.run.dir={tmp_path / 'out'}")
    assert run.code == 0, run.err
    for folder in ("001-a", "002-b"):
        assert read_pfm(tmp_path / "out" / folder / "fused_disparity.pfm").shape == SIZE
    # a folder of frames is a sequence: one model for all of them, and the rate it ran at
    rate = re.search(r"2 frames in ([\d.]+) s: ([\d.]+) frames/s \(([\d.]+) frames/s after the first", run.out)
    assert rate, run.out
    total, fps, after = (float(g) for g in rate.groups())
    # the total is printed to 0.1 s, the rate from the exact total: equal within that rounding
    assert 2 / (total + 0.05) <= fps <= 2 / max(total - 0.05, 1e-9) and after > 0


def test_a_pixel_without_measurable_parallax_has_unknown_depth_and_no_point(tmp_path):
    import torch

    from mestereo.apps.infer import write_outputs
    from mestereo.evaluation.scene import SceneResult

    h, w = 4, 5
    fused = torch.full((1, h, w), 2.0)
    fused[0, 0, :3] = torch.tensor([0.0, 1e-20, 0.05])  # below 1/16 px: no parallax to measure (doffs = 0)
    fused[0, 1, 0] = 0.0625  # the step itself is measured
    result = SceneResult(name="s", left=torch.rand(2, 3, h, w), disparities=fused.expand(2, 1, h, w).clone(),
                         weights=torch.full((2, 1, h, w), 0.5), fused=fused, fused_image=torch.rand(3, h, w),
                         gt=None, calib={"baseline": 0.1, "focal": 100.0, "doffs": 0.0}, evs=None)
    write_outputs(tmp_path, result, min_confidence=0.0)
    depth = read_pfm(tmp_path / "depth.pfm")
    assert np.isinf(depth[0, :3]).all()  # unknown, as Middlebury writes it; not 1e22 baselines away
    assert depth[1, 0] == pytest.approx(0.1 * 100 / 0.0625) and depth[2, 2] == pytest.approx(0.1 * 100 / 2.0)
    header, payload = ply_header(tmp_path / "point_cloud.ply")
    assert header[2] == f"element vertex {h * w - 3}"
    z = np.frombuffer(payload, dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3)])["xyz"][:, 2]
    assert z.max() == pytest.approx(0.1 * 100 / 0.0625)
    # with a doffs the parallax is d + doffs: the same disparities all have depth
    write_outputs(tmp_path / "doffs", SceneResult(**{**result.__dict__, "calib": {**result.calib, "doffs": 1.0}}))
    assert np.isfinite(read_pfm(tmp_path / "doffs" / "depth.pfm")).all()


def test_min_disparity_that_is_not_a_number_of_pixels_is_a_user_error(exposures, tmp_path):
    run = run_app("infer", f"data.root={exposures}", "infer.min_disparity=-1", f"hydra.run.dir={tmp_path}")
    assert run.code == 2 and "infer.min_disparity" in run.err
