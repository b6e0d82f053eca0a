"""mestereo.image: the 8-bit conversion and the PNG writer every picture goes through."""

import io as bytes_io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image
from skimage import io

from mestereo.image import encode_png, write_png


@pytest.mark.parametrize("shape", [(5, 7), (5, 7, 3), (1, 1), (1, 9, 3), (37, 1), (123, 77, 3)])
def test_png_round_trips_exactly(tmp_path, shape):
    image = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    path = write_png(tmp_path / "new" / "folder" / "x.png", image)
    assert path.exists() and np.array_equal(io.imread(path), image)


def test_png_compression_level_trades_size_not_content(tmp_path):
    ramp = np.tile(np.arange(256, dtype=np.uint8), (64, 4))  # compressible
    fast, small = write_png(tmp_path / "fast.png", ramp, 1), write_png(tmp_path / "small.png", ramp, 9)
    assert np.array_equal(io.imread(fast), io.imread(small))
    assert small.stat().st_size <= fast.stat().st_size


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.float32), np.zeros((4, 4, 4), np.uint8),
                                 np.zeros((2, 2, 2, 3), np.uint8), [[0, 1]]])
def test_png_refuses_what_it_cannot_write_and_writes_nothing(tmp_path, bad):
    with pytest.raises(ValueError, match="image must be a uint8"):
        write_png(tmp_path / "x.png", bad)
    assert not (tmp_path / "x.png").exists()


def test_png_file_by_hand():
    # a 2 x 2 grey image: signature, IHDR (width, height, 8 bits, grey), one IDAT whose rows are filtered "Up"
    # (filter byte 2, then the difference from the row above modulo 256), IEND; every chunk's CRC-32 checks
    data = encode_png(np.array([[10, 200], [30, 100]], dtype=np.uint8))
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, at = [], 8
    while at < len(data):
        (length,) = struct.unpack(">I", data[at : at + 4])
        kind, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + length]
        (crc,) = struct.unpack(">I", data[at + 8 + length : at + 12 + length])
        assert crc == zlib.crc32(kind + body)
        chunks.append((kind, body))
        at += 12 + length
    assert [k for k, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"]
    assert struct.unpack(">IIBBBBB", chunks[0][1]) == (2, 2, 8, 0, 0, 0, 0)
    assert list(zlib.decompress(chunks[1][1])) == [2, 10, 200, 2, 20, 156]  # 100 - 200 = -100 = 156 mod 256


@pytest.mark.parametrize("level", [0, 1, 9])
def test_png_is_a_valid_file_for_pillow_at_every_level(level):
    image = np.random.default_rng(level).integers(0, 256, (31, 45, 3), dtype=np.uint8)
    data = encode_png(image, level)
    Image.open(bytes_io.BytesIO(data)).verify()  # checks the chunks and their CRCs
    back = Image.open(bytes_io.BytesIO(data))
    assert back.mode == "RGB" and np.array_equal(np.asarray(back), image)


@pytest.mark.parametrize("level", [-1, 10, 1.0, True])
def test_png_refuses_a_bad_compression_level(tmp_path, level):
    with pytest.raises(ValueError, match="compress_level"):
        write_png(tmp_path / "x.png", np.zeros((2, 2), np.uint8), level)
    assert not (tmp_path / "x.png").exists()
