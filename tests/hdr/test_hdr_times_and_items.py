import numpy as np
import pytest
import torch
from PIL import Image

from mestereo.evaluation.radiance import log_radiance_psnr
from mestereo.hdr import capture_times, item_times, radiance_from_item, read_hdr, read_times_file, save_radiance
from mestereo.hdr.times import EXIF_IFD, EXPOSURE_TIME, F_NUMBER, ISO_SPEED, exif_exposure


def _jpeg(path, time, f_number=None, iso=None):
    exif = Image.Exif()
    ifd = exif.get_ifd(EXIF_IFD)
    ifd[EXPOSURE_TIME] = time
    if f_number is not None:
        ifd[F_NUMBER] = f_number
    if iso is not None:
        ifd[ISO_SPEED] = iso
    Image.fromarray(np.full((4, 6, 3), 128, np.uint8)).save(path, exif=exif)
    return path


def test_exif_times_with_aperture_and_iso(tmp_path):
    a = _jpeg(tmp_path / "a.jpg", 1 / 250, 8.0, 100)
    b = _jpeg(tmp_path / "b.jpg", 1 / 60, 8.0, 100)
    c = _jpeg(tmp_path / "c.jpg", 1 / 60, 4.0, 200)  # two stops wider, one stop more gain
    assert exif_exposure(a) == {"time": pytest.approx(1 / 250), "f_number": 8.0, "iso": 100.0}
    times = capture_times([a, b, c])
    torch.testing.assert_close(times, torch.tensor([1 / 250, 1 / 60, 8 / 60], dtype=torch.float64))


def test_a_bracket_tagged_in_part_gives_no_times_and_says_why(tmp_path, caplog):
    from PIL import Image

    a = _jpeg(tmp_path / "a.jpg", 1 / 250, 8.0, 100)
    b = _jpeg(tmp_path / "b.jpg", 1 / 60, 8.0, 100)
    Image.new("RGB", (4, 4)).save(tmp_path / "c.jpg")  # no EXIF
    assert capture_times([a, b, tmp_path / "c.jpg"]) is None
    assert "1 of 3 images have no EXIF exposure time (c.jpg), and there is no exposures.txt" in caplog.text


def test_exposures_txt_beside_the_views(tmp_path):
    left = tmp_path / "left"
    left.mkdir()
    paths = []
    for name in ("0.png", "1.png"):
        Image.fromarray(np.zeros((2, 2, 3), np.uint8)).save(left / name)
        paths.append(left / name)
    assert capture_times(paths) is None
    (tmp_path / "exposures.txt").write_text("# name seconds\n1.png 1/30\n0.png 1/120\n")
    torch.testing.assert_close(capture_times(paths), torch.tensor([1 / 120, 1 / 30], dtype=torch.float64))
    (tmp_path / "exposures.txt").write_text("0.01\n")
    with pytest.raises(ValueError, match="1 exposure times for 2 images"):
        capture_times(paths)
    (tmp_path / "exposures.txt").write_text("0.01\n-1\n")
    with pytest.raises(ValueError, match="exposures.txt:2: exposure time must be > 0"):
        read_times_file(tmp_path / "exposures.txt")


@pytest.mark.parametrize(("value", "word"), [("1e400", "not an exposure time"), ("1e-300", "outside"),
                                            ("1e9", "outside")])
def test_an_exposure_time_out_of_range_is_refused_with_its_line(tmp_path, value, word):
    (tmp_path / "exposures.txt").write_text(f"0.png 1/30\n1.png {value}\n")
    with pytest.raises(ValueError, match=f"exposures.txt:2: .*{word}"):
        read_times_file(tmp_path / "exposures.txt")


def test_an_exposures_txt_that_is_not_text_names_the_file(tmp_path):
    (tmp_path / "exposures.txt").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ValueError, match="exposures.txt: not a text file"):
        read_times_file(tmp_path / "exposures.txt")


def test_item_times():
    torch.testing.assert_close(item_times({"evs": [-1.0, 1.0]}), torch.tensor([0.5, 2.0], dtype=torch.float64))
    torch.testing.assert_close(item_times({"times": [0.1, 0.2], "evs": [0.0, 1.0]}),
                               torch.tensor([0.1, 0.2], dtype=torch.float64))
    with pytest.raises(ValueError, match="neither 'times' nor 'evs'"):
        item_times({"stereo": torch.zeros(1)})


def test_radiance_of_a_simulated_item_is_the_truth_up_to_scale(tmp_path):
    from mestereo.data import simulate_stereo_exposures

    g = torch.Generator().manual_seed(0)
    truth = torch.exp(torch.randn(2, 3, 40, 50, generator=g)) * 0.2  # linear radiance, both views
    evs = [-3.0, -1.0, 1.0, 3.0]
    stack = simulate_stereo_exposures(truth, evs, linear_input=True, noise=False)
    radiance, response = radiance_from_item({"stereo": stack, "evs": evs})
    assert radiance.shape == (3, 40, 50) and response.shape == (256, 3)
    assert log_radiance_psnr(radiance, truth[0]) > 30
    paths = save_radiance(tmp_path, radiance, exr=False)
    assert [p.name for p in paths] == ["fused_radiance.hdr", "fused_radiance.png"]
    back = read_hdr(paths[0])
    assert ((back - radiance).abs() <= radiance.amax(0) / 256 + 1e-30).all()
    png = np.asarray(Image.open(paths[1]))
    assert png.shape == (40, 50, 3) and png.dtype == np.uint8 and png.std() > 10


@pytest.mark.parametrize("name", ["debevec", "robertson", "learnable"])
def test_hdr_configs_compose_and_build_the_merge(name):
    from hydra.utils import instantiate

    from mestereo.config import compose
    from mestereo.hdr import HDRMerge, ReinhardTonemap

    cfg = compose([f"+hdr={name}"]).hdr
    merge, tonemap = instantiate(cfg.merge), instantiate(cfg.tonemap)
    assert isinstance(merge, HDRMerge) and isinstance(tonemap, ReinhardTonemap)
    assert merge.method == ("robertson" if name == "robertson" else "debevec")
    assert merge.learnable == (name == "learnable")
    assert cfg.calibrate.samples == 70 and cfg.exr is None
