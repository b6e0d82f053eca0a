"""The user's own captures: folder layouts, explicit lists, calibration and every bad-input case."""

import re

import numpy as np
import pytest
import torch
from ondisk import random_image, save_png

from mestereo.data import DataFileError, MissingDataError, StereoFolder


def write_capture(folder, names=("0_ev-2", "1_ev0", "2_ev+2"), height=6, width=8, calib=True):
    rng = np.random.default_rng(3)
    images = {}
    for side in ("left", "right"):
        for name in names:
            images[side, name] = random_image(rng, height, width)
            save_png(folder / side / f"{name}.png", images[side, name])
    if calib:
        (folder / "calib.txt").write_text("cam0=[500 0 4; 0 500 3; 0 0 1]\ndoffs=2\nbaseline=120\n")
    return images


def as_tensor(image):
    return torch.from_numpy(image).permute(2, 0, 1).float() / 255


def test_folder_layout_in_name_order_with_calibration(tmp_path):
    images = write_capture(tmp_path / "garden", names=("b", "c", "a"))
    dataset = StereoFolder(tmp_path / "garden")
    item = dataset[0]
    assert len(dataset) == 1 and item["name"] == "garden" and "disparity" not in item
    assert item["stereo"].shape == (3, 2, 3, 6, 8)
    for slot, name in enumerate(("a", "b", "c")):
        assert torch.equal(item["stereo"][slot, 0], as_tensor(images["left", name]))
        assert torch.equal(item["stereo"][slot, 1], as_tensor(images["right", name]))
    assert (item["calib"]["focal"], item["calib"]["doffs"], item["calib"]["baseline"]) == (500.0, 2.0, 120.0)


def test_exposure_times_from_exposures_txt_beside_the_views(tmp_path):
    write_capture(tmp_path / "garden", calib=False)
    assert "times" not in StereoFolder(tmp_path / "garden")[0]  # neither EXIF nor exposures.txt
    (tmp_path / "garden" / "exposures.txt").write_text("2_ev+2.png 4\n0_ev-2.png 1/4  # darkest\n1_ev0.png 1\n")
    times = StereoFolder(tmp_path / "garden")[0]["times"]
    assert times.dtype == torch.float64 and times.tolist() == [0.25, 1.0, 4.0]  # in the images' order


def test_exposure_times_from_exif(tmp_path):
    from PIL import Image

    write_capture(tmp_path / "garden", calib=False)
    for k, seconds in enumerate((1 / 200, 1 / 50, 1 / 12.5)):  # cameras write EXIF into JPEGs
        path = next((tmp_path / "garden" / "left").glob(f"{k}_*.png"))
        exif = Image.Exif()
        exif.get_ifd(0x8769)[0x829A] = seconds  # ExposureTime
        with Image.open(path) as image:
            image.save(path.with_suffix(".jpg"), exif=exif)
        path.unlink()
    np.testing.assert_allclose(StereoFolder(tmp_path / "garden")[0]["times"].numpy(), [0.005, 0.02, 0.08])


def test_folder_of_scenes_and_explicit_lists(tmp_path):
    write_capture(tmp_path / "scenes" / "one", calib=False)
    write_capture(tmp_path / "scenes" / "two")
    dataset = StereoFolder(tmp_path / "scenes")
    assert [dataset[i]["name"] for i in range(2)] == ["one", "two"]
    assert dataset[0]["calib"] == {} and dataset[1]["calib"]["baseline"] == 120.0
    folder = tmp_path / "scenes" / "one"
    left = [folder / "left" / "0_ev-2.png", folder / "left" / "2_ev+2.png"]
    right = [folder / "right" / "0_ev-2.png", folder / "right" / "2_ev+2.png"]
    explicit = StereoFolder(left=left, right=right, calib={"focal": 1.0, "doffs": 0.0, "baseline": 2.0})
    item = explicit[0]
    assert item["stereo"].shape == (2, 2, 3, 6, 8) and item["calib"]["baseline"] == 2.0
    assert torch.equal(item["stereo"][1], dataset[0]["stereo"][2])


def test_a_sequence_shares_the_calibration_beside_its_frames_and_ignores_hidden_files(tmp_path):
    root = tmp_path / "sequence"
    for frame in ("f01", "f02"):
        write_capture(root / frame, calib=False)
    (root / "calib.txt").write_text("focal=300\ndoffs=0\nbaseline=100\n")
    write_capture(root / "f03")  # its own calib.txt wins
    (root / "f01" / "left" / "._0_ev-2.png").write_bytes(b"\x00\x05\x16\x07")  # macOS metadata, not an image
    (root / "notes").mkdir()  # a folder without views is not a frame
    dataset = StereoFolder(root)
    assert [dataset[i]["name"] for i in range(3)] == ["f01", "f02", "f03"]
    assert [dataset[i]["calib"]["focal"] for i in range(3)] == [300.0, 300.0, 500.0]
    assert dataset[0]["stereo"].shape[0] == 3


def test_a_frame_with_one_view_only_is_an_error_not_skipped(tmp_path):
    root = tmp_path / "sequence"
    write_capture(root / "f01", calib=False)
    write_capture(root / "f02", calib=False)
    for path in sorted((root / "f02" / "left").iterdir()):
        path.unlink()
    (root / "f02" / "left").rmdir()
    with pytest.raises(MissingDataError, match=re.escape(str(root / "f02" / "left"))):
        StereoFolder(root)


def test_a_root_that_is_a_file_or_one_view_says_so(tmp_path):
    write_capture(tmp_path / "garden")
    image = next((tmp_path / "garden" / "left").iterdir())
    with pytest.raises(DataFileError, match="a file, not a folder"):
        StereoFolder(image)
    with pytest.raises(DataFileError, match="holds images but no left/ and right/ folders"):
        StereoFolder(tmp_path / "garden" / "left")


def test_a_root_under_the_home_folder_may_be_written_with_a_tilde(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    write_capture(tmp_path / "garden")
    assert StereoFolder("~/garden")[0]["name"] == "garden"


@pytest.mark.parametrize("case", ["size", "empty", "unreadable", "calib", "count", "missing_right", "no_scene"])
def test_bad_input_is_one_clear_line(tmp_path, case):
    folder = tmp_path / "capture"
    write_capture(folder)
    expected = {
        "size": "right/2_ev+2.png: image size 9x6 differs from 8x6",
        "empty": "right: empty folder",
        "unreadable": "left/1_ev0.png: unreadable image",
        "calib": "calib.txt: calibration lacks baseline",
        "count": "3 left images but 2 right images",
        "missing_right": "right: missing folder of right images",
        "no_scene": "empty folder: expected left/ and right/",
    }[case]
    if case == "size":
        save_png(folder / "right" / "2_ev+2.png", np.zeros((6, 9, 3), dtype=np.uint8))
    elif case == "empty":
        for path in (folder / "right").iterdir():
            path.unlink()
    elif case == "unreadable":
        (folder / "left" / "1_ev0.png").write_bytes(b"\x89PNG broken")
    elif case == "calib":
        (folder / "calib.txt").write_text("cam0=[500 0 4; 0 500 3; 0 0 1]\ndoffs=2\n")
    elif case == "count":
        (folder / "right" / "1_ev0.png").unlink()
    elif case == "missing_right":
        for path in (folder / "right").iterdir():
            path.unlink()
        (folder / "right").rmdir()
    elif case == "no_scene":
        folder = tmp_path / "nothing"
        folder.mkdir()
    with pytest.raises(ValueError, match=re.escape(expected)) as info:
        StereoFolder(folder)[0]
    assert "\n" not in str(info.value) and isinstance(info.value, DataFileError)


def test_missing_paths_and_arguments(tmp_path):
    with pytest.raises(MissingDataError, match="absent: missing folder"):
        StereoFolder(tmp_path / "absent")
    with pytest.raises(MissingDataError, match="l.png: missing image file"):
        StereoFolder(left=[tmp_path / "l.png"], right=[tmp_path / "r.png"])
    with pytest.raises(ValueError, match="needs a root folder or explicit"):
        StereoFolder()
    with pytest.raises(ValueError, match="needs both left and right"):
        StereoFolder(left=[tmp_path / "l.png"])
    with pytest.raises(ValueError, match="calib lacks doffs"):
        write_capture(tmp_path / "c", calib=False)
        StereoFolder(tmp_path / "c", calib={"focal": 1.0, "baseline": 1.0})
