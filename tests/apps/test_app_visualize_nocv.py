"""Pictures without OpenCV (an optional extra): labels are drawn with Pillow."""

import sys

import numpy as np
import pytest
import torch

from mestereo.evaluation import visualize as vis


@pytest.fixture
def no_cv2(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # `import cv2` now raises ImportError


def test_label_draws_white_text_on_a_dark_box_without_opencv(no_cv2):
    with pytest.raises(ImportError):
        import cv2  # noqa: F401
    tile = np.full((60, 400, 3), 120, np.uint8)
    out = vis.label(tile, "EV +2 disparity")
    assert out.shape == tile.shape and out.dtype == np.uint8
    assert (tile == 120).all()  # the input is left as it was
    assert out[0, 0].tolist() == [0, 0, 0]  # the box starts at the corner
    text_rows = np.nonzero((out == 255).all(-1).any(1))[0]
    text_cols = np.nonzero((out == 255).all(-1).any(0))[0]
    assert text_rows.size and text_cols.size  # white text inside ...
    box = (out == 0).all(-1)
    assert box[: text_rows.max() + 1, : text_cols.max() + 1].any() and not box[-1].any()  # ... a box at the top
    assert (out[-1] == 120).all() and (out[:, -1] == 120).all()  # the rest of the tile untouched
    longer = vis.label(tile, "EV +2 disparity, fused")
    assert (longer == 0).all(-1).sum() > box.sum()  # the box fits the text


def test_overview_grid_needs_no_opencv(no_cv2):
    tile = vis.colorize(torch.rand(1, 40, 64) * 10, 0.0, 10.0)
    picture = vis.grid([[("a", tile), ("b", tile)], [("c", tile), None]], tile_width=64, gap=2)
    assert picture.shape == (82, 130, 3)
    assert (picture[42:, 66:] == 255).all()


def test_opencv_paths_say_how_to_install_it(no_cv2):
    from mestereo.stereo import SGBMStereo

    with pytest.raises(ImportError, match=r"pip install .mestereo\[cv\].") as err:
        SGBMStereo()(torch.rand(1, 2, 3, 16, 32))
    assert "\n" not in str(err.value)
