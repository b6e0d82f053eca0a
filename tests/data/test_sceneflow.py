"""SceneFlow FlyingThings3D reader on a tiny tree in the real layout."""

import numpy as np
import pytest
import torch
from ondisk import write_sceneflow

from mestereo.data import DataFileError, MissingDataError, SceneFlow, write_pfm


def test_frames_disparity_and_calibration(tmp_path):
    written = write_sceneflow(tmp_path, frames=(6, 7))
    write_sceneflow(tmp_path, subset="B", sequence="0003", frames=(10,))
    dataset = SceneFlow(tmp_path, pass_="clean", split="train")
    assert len(dataset) == 3
    item = dataset[1]
    assert item["name"] == "TRAIN/A/0000/0007"
    left, right, disparity = written[7]
    assert torch.equal(item["stereo"][1, 0], torch.from_numpy(left).permute(2, 0, 1).float() / 255)
    assert torch.equal(item["stereo"][1, 1], torch.from_numpy(right).permute(2, 0, 1).float() / 255)
    np.testing.assert_array_equal(item["disparity"][0].numpy(), disparity)
    calib = item["calib"]
    assert (calib["focal"], calib["baseline"], calib["doffs"]) == (1050.0, 1.0, 0.0)
    assert (calib["width"], calib["height"]) == (14, 10)
    assert SceneFlow(tmp_path, subsets=("B",))[0]["name"] == "TRAIN/B/0003/0010"


def test_passes_splits_and_errors(tmp_path):
    write_sceneflow(tmp_path, pass_="final", split="TEST", frames=(6,))
    assert len(SceneFlow(tmp_path, pass_="final", split="test", exposure={"evs": None})) == 1
    with pytest.raises(MissingDataError, match="frames_cleanpass/TEST: missing FlyingThings3D frames folder"):
        SceneFlow(tmp_path, pass_="clean", split="test")
    with pytest.raises(ValueError, match="pass_ must be"):
        SceneFlow(tmp_path, pass_="albedo")
    disparity = tmp_path / "disparity" / "TEST" / "A" / "0000" / "left" / "0006.pfm"
    write_pfm(disparity, np.zeros((3, 3), dtype=np.float32))
    with pytest.raises(DataFileError, match=r"0006.pfm: disparity of shape \(3, 3\)"):
        SceneFlow(tmp_path, pass_="final", split="test")[0]
    disparity.unlink()
    with pytest.raises(MissingDataError, match=r"left/0006.pfm: missing PFM file"):
        SceneFlow(tmp_path, pass_="final", split="test")[0]
