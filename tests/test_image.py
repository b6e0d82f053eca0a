"""mestereo.image: the 8-bit conversion and the PNG writer every picture goes through."""

import numpy as np
import pytest
from skimage import io

from mestereo.image import write_png


@pytest.mark.parametrize("shape", [(5, 7), (5, 7, 3), (1, 1)])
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
