"""OAK-D pairs (stereodemo layout): grey PNG pairs and stereodemo_calibration.json, written here in that format."""

import json

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from ondisk import save_png

from mestereo.config import compose
from mestereo.data import DataFileError, MissingDataError, OakDPairs
from mestereo.data.oakd import read_oakd_calibration

# the field structure of the file the stereodemo package ships (values of its OAK-D rig)
CALIBRATION = {"width": 640, "height": 480, "baseline_meters": 0.075, "fx": 451.0344543457031,
               "fy": 451.0344543457031, "cx0": 299.03839111328125, "cx1": 301.5, "cy": 255.16502380371094,
               "depth_range": [1.0, 5.0], "left_image_rect_normalized": [0, 0.0417, 0.9547, 1]}


def write_pairs(root, names=("toy", "corridor"), height=12, width=16, calibration=CALIBRATION):
    rng = np.random.default_rng(0)
    images = {}
    for name in names:
        for side in ("left", "right"):
            images[name, side] = rng.integers(0, 256, (height, width), dtype=np.uint8)
            save_png(root / f"{name}_{side}.png", images[name, side])
    if calibration is not None:
        (root / "stereodemo_calibration.json").write_text(json.dumps(calibration, indent=4))
    return images


def test_pairs_in_name_order_grey_as_rgb_with_the_scaled_calibration(tmp_path):
    images = write_pairs(tmp_path)
    pairs = OakDPairs(tmp_path)
    assert len(pairs) == 2 and [pairs[i]["name"] for i in range(2)] == ["corridor", "toy"]
    item = pairs[1]
    assert set(item) == {"stereo", "calib", "name"} and item["stereo"].shape == (1, 2, 3, 12, 16)
    for view, side in enumerate(("left", "right")):
        expected = torch.from_numpy(images["toy", side]).float() / 255
        for channel in range(3):
            assert torch.equal(item["stereo"][0, view, channel], expected)
    calib = item["calib"]
    factor = 16 / 640  # images 40x smaller than the calibrated size
    assert calib["focal"] == pytest.approx(CALIBRATION["fx"] * factor)
    assert calib["doffs"] == pytest.approx((301.5 - 299.03839111328125) * factor)
    assert calib["baseline"] == pytest.approx(75.0) and (calib["width"], calib["height"]) == (16, 12)
    assert calib["depth_range"] == [1.0, 5.0]


def test_full_size_calibration_is_kept_and_none_without_the_file(tmp_path):
    write_pairs(tmp_path / "a", names=("desk",), height=480, width=640)
    assert read_oakd_calibration(tmp_path / "a" / "stereodemo_calibration.json")["focal"] == CALIBRATION["fx"]
    assert OakDPairs(tmp_path / "a")[0]["calib"]["focal"] == CALIBRATION["fx"]
    write_pairs(tmp_path / "b", calibration=None)
    assert OakDPairs(tmp_path / "b")[0]["calib"] == {}


@pytest.mark.parametrize("case", ["folder", "empty", "right", "json", "field", "aspect"])
def test_bad_input_is_one_clear_line(tmp_path, case):
    root = tmp_path / "oakd"
    write_pairs(root)
    calib = root / "stereodemo_calibration.json"
    if case == "folder":
        root = tmp_path / "nowhere"
    elif case == "empty":
        for f in root.glob("*.png"):
            f.unlink()
    elif case == "right":
        (root / "toy_right.png").unlink()
    elif case == "json":
        calib.write_text("{width: 640")
    elif case == "field":
        calib.write_text(json.dumps({k: v for k, v in CALIBRATION.items() if k != "fx"}))
    elif case == "aspect":
        calib.write_text(json.dumps({**CALIBRATION, "height": 400}))
    expected = {"folder": (MissingDataError, "missing folder"), "empty": (DataFileError, "no <name>_left.png"),
                "right": (MissingDataError, "missing right image of toy_left.png"),
                "json": (DataFileError, "not a JSON calibration"), "field": (DataFileError, "lacks fx"),
                "aspect": (DataFileError, "aspect")}[case]
    with pytest.raises(expected[0], match=expected[1]) as err:
        OakDPairs(root)[0]
    assert "\n" not in str(err.value)


def test_config_needs_a_root_and_instantiates(tmp_path):
    from omegaconf import OmegaConf

    assert OmegaConf.is_missing(compose(["data=oakd"]).data, "root")
    write_pairs(tmp_path)
    dataset = instantiate(compose(["data=oakd", f"data.root={tmp_path}"]).data.dataset)
    assert isinstance(dataset, OakDPairs) and len(dataset) == 2


def test_docstring_examples():
    import doctest

    import mestereo.data.oakd as module

    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
