"""PFM reading and writing, against byte strings built by hand with struct."""

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mestereo.data import DataFileError, MissingDataError, read_disparity_pfm, read_pfm, write_pfm


def hand_pfm(rows_top_first, colour=False, little=True, scale_text=None):
    """PFM bytes written by hand: header, then rows from the bottom of the image up."""
    rows = np.asarray(rows_top_first, dtype=np.float64)
    height, width = rows.shape[:2]
    scale = scale_text or (b"-1.0" if little else b"1.0")
    header = (b"PF" if colour else b"Pf") + b"\n" + f"{width} {height}".encode() + b"\n" + scale + b"\n"
    values = [v for row in rows[::-1] for v in np.ravel(row)]
    return header + struct.pack(("<" if little else ">") + "f" * len(values), *values)


def test_grey_little_endian_by_hand(tmp_path):
    image = [[1.0, 2.0, 3.0], [4.0, 5.0, np.inf]]
    path = tmp_path / "g.pfm"
    path.write_bytes(hand_pfm(image))
    out = read_pfm(path)
    assert out.dtype == np.float32 and out.shape == (2, 3)
    np.testing.assert_array_equal(out, np.array(image, dtype=np.float32))  # top row first, inf kept


def test_colour_big_endian_by_hand(tmp_path):
    image = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3) - 5.5
    path = tmp_path / "c.pfm"
    path.write_bytes(hand_pfm(image, colour=True, little=False, scale_text=b"1"))
    np.testing.assert_array_equal(read_pfm(path), image)


def test_header_on_one_line_with_spaces(tmp_path):
    data = b"Pf 2 1 -0.5\n" + struct.pack("<2f", 7.0, 8.0)
    path = tmp_path / "one_line.pfm"
    path.write_bytes(data)
    np.testing.assert_array_equal(read_pfm(path), [[7.0, 8.0]])


@pytest.mark.parametrize("little", [True, False])
@pytest.mark.parametrize("shape", [(3, 4), (3, 4, 3)])
def test_writer_matches_hand_bytes(tmp_path, little, shape):
    image = np.random.default_rng(0).normal(size=shape).astype(np.float32)
    path = tmp_path / "w.pfm"
    write_pfm(path, image, little_endian=little)
    assert path.read_bytes() == hand_pfm(image, colour=len(shape) == 3, little=little)
    np.testing.assert_array_equal(read_pfm(path), image)


def test_writer_accepts_tensor_and_keeps_inf(tmp_path):
    import torch

    image = torch.tensor([[np.inf, 1.0], [2.0, -np.inf]])
    write_pfm(tmp_path / "t.pfm", image)
    np.testing.assert_array_equal(read_pfm(tmp_path / "t.pfm"), image.numpy())


@settings(max_examples=25, deadline=None)
@given(arrays(np.float32, st.tuples(st.integers(1, 6), st.integers(1, 6)),
              elements=st.floats(-1e6, 1e6, width=32) | st.just(np.inf)),
       st.booleans())
def test_round_trip_property(tmp_path_factory, image, little):
    path = tmp_path_factory.mktemp("pfm") / "p.pfm"
    write_pfm(path, image, little_endian=little)
    np.testing.assert_array_equal(read_pfm(path), image)


@pytest.mark.parametrize(
    "data, message",
    [
        (hand_pfm([[1.0, 2.0]])[:-3], "truncated"),
        (hand_pfm([[1.0, 2.0]]) + b"\0\0\0\0", "does not match"),
        (b"P6\n2 1\n-1\n" + b"\0" * 8, "neither PF nor Pf"),
        (b"Pf\n2 x\n-1\n" + b"\0" * 8, "bad PFM header"),
        (b"Pf\n0 1\n-1\n", "bad PFM header"),
        (b"Pf\n2 1\n0\n" + b"\0" * 8, "bad PFM header"),
        (b"Pf\n2", "bad PFM header"),
        (b"", "bad PFM header"),
    ],
)
def test_bad_files_name_the_file(tmp_path, data, message):
    path = tmp_path / "bad.pfm"
    path.write_bytes(data)
    with pytest.raises(DataFileError, match=message) as info:
        read_pfm(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(MissingDataError, match="missing PFM file"):
        read_pfm(tmp_path / "nope.pfm")
    with pytest.raises(FileNotFoundError):
        read_pfm(tmp_path / "nope.pfm")


def test_writer_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"\(H, W\) or \(H, W, 3\)"):
        write_pfm(tmp_path / "x.pfm", np.zeros((2, 2, 2)))
    with pytest.raises(ValueError):
        write_pfm(tmp_path / "x.pfm", np.zeros(5))


def test_disparity_pfm_turns_inf_into_nan_and_checks_size(tmp_path):
    path = tmp_path / "disp0.pfm"
    write_pfm(path, np.array([[np.inf, 2.5], [3.0, 4.0]], dtype=np.float32))
    disparity = read_disparity_pfm(path, (2, 2))
    assert disparity.shape == (1, 2, 2) and disparity[0, 0, 0].isnan() and disparity[0, 0, 1] == 2.5
    with pytest.raises(DataFileError, match="disp0.pfm: disparity of shape"):
        read_disparity_pfm(path, (3, 2))


def test_windows_line_ends_after_the_header(tmp_path):
    data = b"Pf\r\n2 1\r\n-1.0\r\n" + struct.pack("<2f", 7.0, 8.0)
    (tmp_path / "crlf.pfm").write_bytes(data)
    np.testing.assert_array_equal(read_pfm(tmp_path / "crlf.pfm"), [[7.0, 8.0]])


def test_a_disparity_map_with_the_wrong_byte_order_sign_is_refused(tmp_path):
    disparity = np.random.default_rng(0).uniform(5, 80, (12, 16)).astype(np.float32)
    disparity[0, :3] = np.inf  # unknown
    data = hand_pfm(disparity, little=True, scale_text=b"1.0")  # little-endian floats under a big-endian scale
    (tmp_path / "disp0.pfm").write_bytes(data)
    with pytest.raises(DataFileError, match="disp0.pfm: its values read as disparities only in the other byte order"):
        read_disparity_pfm(tmp_path / "disp0.pfm")
    write_pfm(tmp_path / "right.pfm", disparity, little_endian=False)  # the same values, told right
    np.testing.assert_array_equal(read_disparity_pfm(tmp_path / "right.pfm")[0].numpy()[:, 3:], disparity[:, 3:])
