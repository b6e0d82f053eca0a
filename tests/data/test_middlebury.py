"""Middlebury 2014 and 2005/2006 readers on tiny scenes written here in the real layouts."""

import numpy as np
import pytest
import torch
from ondisk import CALIB_2014, save_png, write_2006_scene, write_2014_scene

from mestereo.data import DataFileError, Middlebury2005, Middlebury2006, Middlebury2014, MissingDataError


def as_tensor(image):
    return torch.from_numpy(image).permute(2, 0, 1).float() / 255


def test_2014_item_keeps_the_original_as_ev0(tmp_path):
    scene = write_2014_scene(tmp_path / "Toy-perfect")
    write_2014_scene(tmp_path / "Other-perfect", seed=1)
    dataset = Middlebury2014(tmp_path)
    assert len(dataset) == 2 and [s.name for s in dataset.scenes] == ["Other-perfect", "Toy-perfect"]
    item = dataset[1]
    assert item["name"] == "Toy-perfect" and item["stereo"].shape == (3, 2, 3, 12, 20)
    assert torch.equal(item["stereo"][1, 0], as_tensor(scene["images"]["im0"]))
    assert torch.equal(item["stereo"][1, 1], as_tensor(scene["images"]["im1"]))
    assert item["stereo"][0].mean() < item["stereo"][1].mean() < item["stereo"][2].mean()
    disparity = item["disparity"]
    assert disparity[0, 0, :3].isnan().all() and (~disparity.isnan()).sum() == 12 * 20 - 3
    np.testing.assert_array_equal(disparity[0, 1].numpy(), scene["disparity"][1])
    calib = item["calib"]
    assert (calib["focal"], calib["doffs"], calib["baseline"], calib["ndisp"]) == (100.5, 3.0, 193.001, 16)


def test_2014_right_image_variants_single_scene_root_and_no_simulation(tmp_path):
    scene = write_2014_scene(tmp_path)
    item = Middlebury2014(tmp_path, {"evs": None}, right_image="im1E")[0]
    assert item["stereo"].shape == (1, 2, 3, 12, 20)
    assert torch.equal(item["stereo"][0, 1], as_tensor(scene["images"]["im1E"]))
    with pytest.raises(ValueError, match="right_image must be one of"):
        Middlebury2014(tmp_path, right_image="im2")


def test_2014_downsample(tmp_path):
    scene = write_2014_scene(tmp_path, height=12, width=20)
    item = Middlebury2014(tmp_path, {"evs": None}, downsample=2)[0]
    left = as_tensor(scene["images"]["im0"])
    torch.testing.assert_close(item["stereo"][0, 0], torch.nn.functional.avg_pool2d(left, 2))
    torch.testing.assert_close(item["disparity"][0, 1:, 2:], torch.from_numpy(scene["disparity"][3::2, 5::2]) / 2)
    assert item["calib"]["focal"] == 50.25 and item["calib"]["doffs"] == 1.5
    assert (item["calib"]["width"], item["calib"]["height"]) == (10, 6)


def test_2014_errors_name_the_file(tmp_path):
    write_2014_scene(tmp_path / "A")
    (tmp_path / "A" / "disp0.pfm").unlink()
    with pytest.raises(MissingDataError, match=r"A/disp0.pfm: missing ground-truth disparity"):
        Middlebury2014(tmp_path)
    assert Middlebury2014(tmp_path, require_disparity=False)[0]["disparity"].isnan().all()

    write_2014_scene(tmp_path / "B")
    (tmp_path / "B" / "im1.png").write_bytes(b"not a png")
    with pytest.raises(DataFileError, match=r"B/im1.png: unreadable image"):
        Middlebury2014(tmp_path / "B")[0]

    write_2014_scene(tmp_path / "C")
    (tmp_path / "C" / "calib.txt").write_text("cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=1\n")
    with pytest.raises(DataFileError, match=r"C/calib.txt: calibration lacks doffs"):
        Middlebury2014(tmp_path / "C")[0]

    write_2014_scene(tmp_path / "D")
    (tmp_path / "D" / "calib.txt").write_text(CALIB_2014.format(width=99, height=12))
    with pytest.raises(DataFileError, match=r"D/calib.txt: width=99 but im0.png is 20x12"):
        Middlebury2014(tmp_path / "D")[0]

    write_2014_scene(tmp_path / "E")
    save_png(tmp_path / "E" / "im1.png", np.zeros((12, 21, 3), dtype=np.uint8))
    with pytest.raises(DataFileError, match=r"E/im1.png: image size 21x12 differs from 20x12"):
        Middlebury2014(tmp_path / "E")[0]

    (tmp_path / "empty" / "not_a_scene").mkdir(parents=True)
    with pytest.raises(MissingDataError, match="empty: no Middlebury 2014 scene"):
        Middlebury2014(tmp_path / "empty")
    with pytest.raises(MissingDataError, match="absent: missing data folder"):
        Middlebury2014(tmp_path / "absent")


def test_2006_real_exposures_darkest_first_third_size(tmp_path):
    scene = write_2006_scene(tmp_path / "Aloe", order=(2, 0, 1), dmin=60)
    dataset = Middlebury2006(tmp_path, illumination=1)
    item = dataset[0]
    assert item["stereo"].shape == (3, 2, 3, 370, 9) and item["name"] == "Aloe"
    # folder Exp1 is the darkest here, then Exp2, then Exp0: the stack follows brightness
    for slot, exposure in enumerate((1, 2, 0)):
        assert torch.equal(item["stereo"][slot, 0], as_tensor(scene["views"][(exposure, "view1")]))
        assert torch.equal(item["stereo"][slot, 1], as_tensor(scene["views"][(exposure, "view5")]))
    # third size (height 370): stored values are 3 x disparity, 0 unknown
    assert item["disparity"][0, :2].isnan().all()
    torch.testing.assert_close(item["disparity"][0, 2:], torch.from_numpy(scene["stored"][2:]).float() / 3)
    assert item["calib"]["focal"] == pytest.approx(3740 / 3) and item["calib"]["doffs"] == pytest.approx(20.0)
    assert item["calib"]["baseline"] == 160.0


def test_2005_scale_from_height_or_given(tmp_path):
    scene = write_2006_scene(tmp_path / "Art", height=555, width=6, order=(0, 1, 2))
    (tmp_path / "Computer" / "Illum1").mkdir(parents=True)  # a scene without ground truth is left out
    half = Middlebury2005(tmp_path, exposures=(0, 2))
    assert len(half) == 1
    item = half[0]
    assert item["stereo"].shape == (2, 2, 3, 555, 6)
    torch.testing.assert_close(item["disparity"][0, 2:], torch.from_numpy(scene["stored"][2:]).float() / 2)
    full = Middlebury2005(tmp_path, scale="full")[0]
    torch.testing.assert_close(full["disparity"][0, 2:], torch.from_numpy(scene["stored"][2:]).float())
    assert full["calib"]["focal"] == 3740.0


def test_2006_errors(tmp_path):
    write_2006_scene(tmp_path / "Odd", height=40, width=5)
    with pytest.raises(DataFileError, match=r"view1.png: height 40 is not full"):
        Middlebury2006(tmp_path)[0]
    assert Middlebury2006(tmp_path, scale="third")[0]["stereo"].shape == (3, 2, 3, 40, 5)
    (tmp_path / "Odd" / "Illum1" / "Exp2" / "view5.png").unlink()
    with pytest.raises(MissingDataError, match=r"Exp2/view5.png: missing view"):
        Middlebury2006(tmp_path)
    with pytest.raises(ValueError, match="illumination must be"):
        Middlebury2006(tmp_path, illumination=4)
    with pytest.raises(ValueError, match="exposures must be distinct"):
        Middlebury2006(tmp_path, exposures=(0, 0))
    write_2006_scene(tmp_path / "Bad", height=370, width=5)
    (tmp_path / "Bad" / "dmin.txt").write_text("sixty")
    with pytest.raises(DataFileError, match=r"dmin.txt: expected one number"):
        Middlebury2006(tmp_path / "Bad")[0]
