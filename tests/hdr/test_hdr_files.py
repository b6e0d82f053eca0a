import re
import sys

import numpy as np
import pytest
import torch

from mestereo.hdr import HDRFileError, float_to_rgbe, read_exr, read_hdr, rgbe_to_float, write_exr, write_hdr

cv2 = pytest.importorskip("cv2")


def _radiance(h, w, seed=0):
    rng = np.random.default_rng(seed)
    x = np.exp(rng.normal(0.0, 3.0, (3, h, w))).astype(np.float32)
    x[:, 0, : w // 2] = 1.5  # a run for the encoder
    if h > 1:
        x[:, 1] = 0.0  # black
    return torch.from_numpy(x)


def _cv_read(path):
    return np.ascontiguousarray(cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1].transpose(2, 0, 1))


@pytest.mark.parametrize(("h", "w"), [(1, 1), (3, 7), (5, 8), (17, 300), (2, 33000)])
def test_round_trip_and_opencv_reads_ours_and_we_read_opencvs(tmp_path, h, w):
    x = _radiance(h, w, seed=h * w)
    top = x.max(0).values.numpy()
    ours = tmp_path / "ours.hdr"
    write_hdr(ours, x)
    back = read_hdr(ours).numpy()
    assert back.shape == (3, h, w) and back.dtype == np.float32
    assert (np.abs(back - x.numpy()) <= top / 256 + 1e-30).all()  # half a mantissa step of the largest channel
    assert (back[:, 1] == 0).all() if h > 1 else True
    assert (np.abs(_cv_read(ours) - x.numpy()) <= top / 128 + 1e-30).all()  # OpenCV drops the half step
    theirs = tmp_path / "theirs.hdr"
    cv2.imwrite(str(theirs), np.ascontiguousarray(x.numpy().transpose(1, 2, 0)[..., ::-1]))
    ref = _cv_read(theirs)
    ours_of_theirs = read_hdr(theirs).numpy()
    # the same mantissas and exponents: ours = OpenCV's decoding + half a step (2^(e - 137))
    exps = float_to_rgbe(ours_of_theirs.transpose(1, 2, 0))[..., 3].astype(np.int32)
    half = np.where(exps > 0, np.ldexp(1.0, exps - 137), 0.0)
    np.testing.assert_allclose(ours_of_theirs, ref + half, rtol=1e-6, atol=0)
    assert abs(ours.stat().st_size - theirs.stat().st_size) < 64  # both run-length encoded alike


def test_rgbe_codec_by_hand():
    rgbe = float_to_rgbe(np.array([[1.0, 0.5, 0.25], [0.0, 0.0, 0.0], [3.0, 0.0, 1e-40]]))
    assert rgbe.tolist() == [[128, 64, 32, 129], [0, 0, 0, 0], [192, 0, 0, 130]]
    np.testing.assert_array_equal(rgbe_to_float(rgbe)[0], [128.5 / 128, 64.5 / 128, 32.5 / 128])


def test_run_length_encoding_compresses_flat_images(tmp_path):
    write_hdr(tmp_path / "flat.hdr", torch.full((3, 10, 500), 0.7))
    assert (tmp_path / "flat.hdr").stat().st_size < 10 * 4 * 20 + 100  # a few run packets per line, not 4 * 500 bytes
    np.testing.assert_allclose(read_hdr(tmp_path / "flat.hdr").numpy(), 0.7, rtol=1 / 128)


def test_exposure_header_is_divided_out(tmp_path):
    path = tmp_path / "x.hdr"
    write_hdr(path, torch.full((3, 2, 3), 4.0))
    data = path.read_bytes().replace(b"FORMAT=", b"EXPOSURE=2\nFORMAT=", 1)
    path.write_bytes(data)
    np.testing.assert_allclose(read_hdr(path).numpy(), 4.0 / 2 * (1 + 1 / 256), rtol=1e-6)


def test_bad_files_and_inputs(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_hdr(tmp_path / "missing.hdr")
    (tmp_path / "png.hdr").write_bytes(b"\x89PNG\r\n")
    with pytest.raises(HDRFileError, match="not a Radiance"):
        read_hdr(tmp_path / "png.hdr")
    good = tmp_path / "good.hdr"
    write_hdr(good, torch.rand(3, 4, 20))
    data = good.read_bytes()
    (tmp_path / "cut.hdr").write_bytes(data[:-30])
    with pytest.raises(HDRFileError, match="truncated"):
        read_hdr(tmp_path / "cut.hdr")
    (tmp_path / "flip.hdr").write_bytes(data.replace(b"-Y 4 +X 20", b"+Y 4 +X 20"))
    with pytest.raises(HDRFileError, match="orientation"):
        read_hdr(tmp_path / "flip.hdr")
    (tmp_path / "xyze.hdr").write_bytes(data.replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze"))
    with pytest.raises(HDRFileError, match="pixel format"):
        read_hdr(tmp_path / "xyze.hdr")
    with pytest.raises(ValueError, match="radiance must hold finite values"):
        write_hdr(good, -torch.ones(3, 2, 2))
    with pytest.raises(ValueError, match="radiance must have shape"):
        write_hdr(good, torch.ones(1, 3, 2, 2))


def test_openexr_round_trip(tmp_path):
    pytest.importorskip("OpenEXR")
    x = _radiance(6, 9).clamp_max(6e4)
    write_exr(tmp_path / "h.exr", x)
    np.testing.assert_allclose(read_exr(tmp_path / "h.exr").numpy(), x.numpy(), rtol=2**-11)
    write_exr(tmp_path / "f.exr", x, half=False)
    np.testing.assert_array_equal(read_exr(tmp_path / "f.exr").numpy(), x.numpy())


def test_openexr_missing_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "OpenEXR", None)
    with pytest.raises(ImportError, match=r'pip install "mestereo\[hdr\]"'):
        write_exr(tmp_path / "x.exr", torch.ones(3, 2, 2))


@pytest.mark.parametrize(("header", "fault"), [
    (b"EXPOSURE=abc\n", "bad header line EXPOSURE=abc"),
    (b"EXPOSURE=0\n", "bad header line EXPOSURE=0"),  # the pixels are divided by it
    (b"EXPOSURE=-2\n", "bad header line EXPOSURE=-2"),
    (b"EXPOSURE=nan\n", "bad header line EXPOSURE=nan"),
])
def test_bad_exposure_lines_name_the_file(tmp_path, header, fault):
    path = tmp_path / "x.hdr"
    write_hdr(path, torch.rand(3, 2, 30))
    path.write_bytes(path.read_bytes().replace(b"FORMAT=", header + b"FORMAT=", 1))
    with pytest.raises(HDRFileError, match=f"^{re.escape(str(path))}: {fault}"):
        read_hdr(path)


@pytest.mark.parametrize("resolution", [b"-Y 999999999 +X 999999999", b"-Y 999999999 +X 300"])
def test_a_resolution_the_file_cannot_hold_is_refused_before_allocating(tmp_path, resolution):
    path = tmp_path / "x.hdr"
    write_hdr(path, torch.rand(3, 2, 300) * 4)  # 2 run-length lines of 300 pixels
    path.write_bytes(path.read_bytes().replace(b"-Y 2 +X 300", resolution))
    with pytest.raises(HDRFileError, match=f"^{re.escape(str(path))}: truncated pixel data or a wrong resolution line"):
        read_hdr(path)


def test_header_lines_may_end_in_crlf(tmp_path):
    lf = tmp_path / "lf.hdr"
    x = torch.rand(3, 5, 40) * 8
    write_hdr(lf, x)
    data = lf.read_bytes().replace(b"FORMAT=", b"EXPOSURE=2\nFORMAT=", 1)
    lf.write_bytes(data)
    pixels = data.index(b"-Y")
    crlf = tmp_path / "crlf.hdr"
    crlf.write_bytes(data[:pixels].replace(b"\n", b"\r\n") + data[pixels:])
    back = read_hdr(crlf)
    # EXPOSURE=2 divided out; RGBE keeps 8 bits of the largest channel
    assert ((back - x / 2).abs() <= x.amax(0) / 2 / 256).all()
    torch.testing.assert_close(back, read_hdr(lf), rtol=0, atol=0)
    also = tmp_path / "also.hdr"  # the resolution line too
    also.write_bytes(data[:pixels].replace(b"\n", b"\r\n") + data[pixels:].replace(b"\n", b"\r\n", 1))
    torch.testing.assert_close(read_hdr(also), back, rtol=0, atol=0)


def test_values_rgbe_cannot_store_are_refused_not_stored_as_black(tmp_path):
    below = np.nextafter(np.float32(2.0**127), np.float32(0))  # the largest float32 RGBE stores
    x = torch.tensor([[[1e38, 1.7e38, float(below)]]]).expand(3, 1, 3).contiguous()
    write_hdr(tmp_path / "ok.hdr", x)
    back = read_hdr(tmp_path / "ok.hdr").numpy()
    assert (np.abs(back - x.numpy()) <= x.numpy() / 256).all()
    assert (np.abs(_cv_read(tmp_path / "ok.hdr") - x.numpy()) <= x.numpy() / 128).all()
    for big in (2.0**127, 2e38, 3e38):
        with pytest.raises(ValueError, match=r"radiance must hold finite values in \[0, 2\^127\): RGBE stores values "
                                             r"below 2\^127 = 1.70141e\+38 only"):
            write_hdr(tmp_path / "big.hdr", torch.full((3, 1, 4), big))
    with pytest.raises(ValueError, match=r"radiance must hold finite values"):  # as before: inf and NaN
        write_hdr(tmp_path / "inf.hdr", torch.full((3, 1, 4), float("inf")))
    for bad in (2.0**127, float("inf"), float("nan"), -1.0):
        with pytest.raises(ValueError, match=r"rgb must hold finite values in \[0, 2\^127\)"):
            float_to_rgbe(np.array([[bad, 1.0, 0.0]]))


def test_damaged_openexr_files_name_the_file(tmp_path):
    exr = pytest.importorskip("OpenEXR")
    good = tmp_path / "good.exr"
    write_exr(good, torch.rand(3, 64, 80))
    data = good.read_bytes()
    for name, content in (("cut.exr", data[: len(data) // 2]), ("junk.exr", b"not an image" * 10),
                          ("empty.exr", b"")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(HDRFileError, match=f"^{re.escape(str(tmp_path / name))}: not a readable OpenEXR file"):
            read_exr(tmp_path / name)
    with exr.File({"type": exr.scanlineimage}, {"Y": np.ones((2, 3), np.float32)}) as f:
        f.write(str(tmp_path / "grey.exr"))
    with pytest.raises(HDRFileError, match=f"^{re.escape(str(tmp_path / 'grey.exr'))}: no R, G, B channel"):
        read_exr(tmp_path / "grey.exr")
