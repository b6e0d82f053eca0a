"""Image and calibration readers on files written here in their on-disk formats."""

import numpy as np
import pytest
import torch
from skimage import io

from mestereo.data import DataFileError, MissingDataError, parse_calib, read_calib, read_image, scale_calib
from mestereo.data.images import read_disparity_png

MOTORCYCLE_CALIB = """cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]
cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]
doffs=124.343
baseline=193.001
width=2964
height=2000
ndisp=270
isint=0
vmin=23
vmax=245
dyavg=0
dymax=0
"""


def save(path, array):
    io.imsave(path, array, check_contrast=False)
    return path


def test_read_image_uint8_rgb(tmp_path):
    array = np.random.default_rng(0).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    image = read_image(save(tmp_path / "a.png", array))
    assert image.shape == (3, 4, 5) and image.dtype == torch.float32
    torch.testing.assert_close(image, torch.from_numpy(array).permute(2, 0, 1).float() / 255)


def test_read_image_16bit_grey_and_alpha(tmp_path):
    grey = np.array([[0, 65535], [32768, 1000]], dtype=np.uint16)
    image = read_image(save(tmp_path / "g16.png", grey))
    torch.testing.assert_close(image, torch.from_numpy(grey.astype(np.float32) / 65535).expand(3, 2, 2))
    rgba = np.zeros((2, 2, 4), dtype=np.uint8)
    rgba[..., 0], rgba[..., 3] = 255, 7
    image = read_image(save(tmp_path / "rgba.png", rgba))
    assert image.shape == (3, 2, 2) and image[0].eq(1).all() and image[1:].eq(0).all()


def test_read_image_converts_cmyk_and_warns_of_clipped_floats(tmp_path, caplog):
    from PIL import Image

    rgb = np.zeros((4, 6, 3), np.uint8)
    rgb[..., 0] = 200  # red
    Image.fromarray(rgb).convert("CMYK").save(tmp_path / "print.tif")  # lossless: the conversion is exact
    image = read_image(tmp_path / "print.tif")
    np.testing.assert_allclose(image[:, 0, 0].numpy(), [200 / 255, 0, 0], atol=1 / 255)
    values = np.full((4, 6, 3), 0.5, np.float32)
    values[0, 0] = 2.0  # one pixel of linear light above white
    Image.fromarray(values[..., 0], mode="F").save(tmp_path / "float.tif")
    assert read_image(tmp_path / "float.tif").max() == 1.0
    assert "float.tif: 4.2 % of the float values lie outside [0, 1] and are clipped" in caplog.text


def test_read_image_errors_name_the_file(tmp_path):
    with pytest.raises(MissingDataError, match="missing image file"):
        read_image(tmp_path / "none.png")
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 3)
    with pytest.raises(DataFileError, match="broken.png: unreadable image") as info:
        read_image(broken)
    assert "\n" not in str(info.value)


def test_read_disparity_png_scale_and_unknown(tmp_path):
    stored = np.array([[0, 90], [45, 255]], dtype=np.uint8)
    disparity = read_disparity_png(save(tmp_path / "disp1.png", stored), factor=3)
    assert disparity.shape == (1, 2, 2) and disparity[0, 0, 0].isnan()
    torch.testing.assert_close(disparity[0, [0, 1, 1], [1, 0, 1]], torch.tensor([30.0, 15.0, 85.0]))


def test_parse_middlebury_calib():
    calib = parse_calib(MOTORCYCLE_CALIB)
    assert calib["focal"] == 3979.911 and calib["doffs"] == 124.343 and calib["baseline"] == 193.001
    assert (calib["width"], calib["height"], calib["ndisp"]) == (2964, 2000, 270)
    assert calib["cam1"].shape == (3, 3) and calib["cam1"][0, 2] == 1369.115
    # doffs is the x-difference of the principal points
    assert abs(calib["cam1"][0, 2] - calib["cam0"][0, 2] - calib["doffs"]) < 1e-9


def test_read_calib_missing_fields_and_bad_lines(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text("cam0=[1 0 0; 0 1 0; 0 0 1]\nwidth=4\n")
    with pytest.raises(DataFileError, match=r"calib.txt: calibration lacks baseline, doffs"):
        read_calib(path)
    path.write_text("doffs=1\nbaseline=oops\n")
    with pytest.raises(DataFileError, match="line 2: bad value for baseline"):
        read_calib(path)
    path.write_text("cam0=[1 0; 0 1]\n")
    with pytest.raises(DataFileError, match="bad value for cam0"):
        read_calib(path)
    with pytest.raises(MissingDataError):
        read_calib(tmp_path / "absent.txt")


def test_focal_line_may_replace_cam0_and_leaves_the_principal_point_to_the_image_centre(tmp_path):
    from mestereo.apps.infer import camera
    from mestereo.geometry import disparity_to_points

    path = tmp_path / "calib.txt"
    path.write_text("focal=700\ndoffs=0\nbaseline=120\n")
    calib = read_calib(path)
    assert calib["focal"] == 700.0 and "cam0" not in calib  # no principal point is made up
    # a point cloud of a constant disparity is centred on the optical axis: x and y from -half to +half the image
    points, _ = disparity_to_points(torch.full((1, 1, 4, 6), 70.0), torch.zeros(1, 3, 4, 6), camera(calib))
    x, y = points[..., 0], points[..., 1]
    assert torch.allclose(x.amin() + x.amax(), torch.zeros(())) and torch.allclose(y.amin() + y.amax(), torch.zeros(()))


@pytest.mark.parametrize(("line", "word"), [("width=0", "width must be a positive"),
                                            ("height=-160", "height must be a positive"),
                                            ("width=1e400", "bad value for width")])
def test_a_size_that_is_not_a_positive_number_of_pixels_is_refused(tmp_path, line, word):
    path = tmp_path / "calib.txt"
    path.write_text(f"focal=700\ndoffs=0\nbaseline=120\n{line}\n")
    with pytest.raises(DataFileError, match=word) as caught:
        read_calib(path)
    assert "calib.txt" in str(caught.value) and "line 4" in str(caught.value)


def test_scale_calib_matches_middlebury_quarter_files():
    # MiddEval3's quarter-size Adirondack calib.txt reads cam0 fx 1038.018, cx 322.037, doffs 53.271,
    # baseline 176.252, 718x496, ndisp 73, vmin 8, vmax 65: the full-size values divided by 4, with
    # ndisp/vmax rounded up and vmin down (the full ndisp/vmin/vmax here are chosen to test that rounding)
    full = parse_calib("cam0=[4152.073 0 1288.147; 0 4152.073 973.571; 0 0 1]\ndoffs=213.084\nbaseline=176.252\n"
                       "ndisp=290\nvmin=35\nvmax=259\nwidth=2872\nheight=1984")
    quarter = scale_calib(full, 0.25)
    assert abs(quarter["focal"] - 1038.018) < 1e-3 and abs(quarter["cam0"][0, 2] - 322.037) < 1e-3
    assert abs(quarter["doffs"] - 53.271) < 1e-3 and quarter["baseline"] == 176.252
    assert (quarter["ndisp"], quarter["vmin"], quarter["vmax"]) == (73, 8.0, 65.0)
    assert (quarter["width"], quarter["height"]) == (718, 496)
    assert quarter["cam0"][2].tolist() == [0.0, 0.0, 1.0]
