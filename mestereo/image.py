"""Image conversions shared by the library."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import torch

#: zlib level of every PNG written (0-9). PNG is lossless at any level; 1 writes a 741x500 photo in about a
#: quarter of the time of level 6 for files about 8 % larger, and the apps write a dozen per frame.
PNG_COMPRESSION = 1

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_FILTER_UP = 2

# OpenCV converts 8-bit images with convertTo(CV_32F, 1/255): a float32 multiply by the rounded
# reciprocal, which differs from x / 255 in the last bit for about a third of the values.
_INV_255 = float(torch.tensor(1.0 / 255.0, dtype=torch.float32))


def to_unit_float(x: torch.Tensor, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """8-bit image tensor (any shape) -> contiguous floating point in [0, 1], bit-identical to OpenCV's conversion.

    Example:
        >>> to_unit_float(torch.tensor([0, 255], dtype=torch.uint8))
        tensor([0., 1.])
    """
    if x.dtype != torch.uint8:
        raise TypeError(f"x must be a uint8 tensor, got dtype {x.dtype}")
    # a permuted HWC array would otherwise keep its strides, and every later pass would pay for them;
    # reordering the bytes first is cheaper than reordering floats
    return x.contiguous().to(dtype) * _INV_255


def write_png(path: str | Path, image: np.ndarray, compress_level: int = PNG_COMPRESSION) -> Path:
    """Write a uint8 ``(H, W)`` or ``(H, W, 3)`` array as PNG (folders created); returns the path.

    Example:
        >>> import tempfile
        >>> path = write_png(Path(tempfile.mkdtemp()) / "a" / "grey.png", np.zeros((2, 3), dtype=np.uint8))
        >>> path.name, path.stat().st_size > 0
        ('grey.png', True)
    """
    data = encode_png(image, compress_level)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def encode_png(image: np.ndarray, compress_level: int = PNG_COMPRESSION) -> bytes:
    """The PNG file of a uint8 ``(H, W)`` (grey) or ``(H, W, 3)`` (RGB) array, 8 bits per sample.

    Every row is stored with PNG's "Up" filter (its difference from the row above, one vectorised pass)
    and the whole in one zlib stream. Pillow and OpenCV (libpng) choose a filter per row by trying all five,
    which takes longer than the compression itself: this writes a 741x500 photo in about half their time (at
    level 1), in files within a few percent of theirs.

    Example:
        >>> data = encode_png(np.array([[10, 20]], dtype=np.uint8))
        >>> data[:8], data[12:16]
        (b'\\x89PNG\\r\\n\\x1a\\n', b'IHDR')
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim not in (2, 3) or (
            image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must be a uint8 (H, W) or (H, W, 3) array, got "
                         f"{getattr(image, 'dtype', type(image).__name__)} {getattr(image, 'shape', '')}")
    if isinstance(compress_level, bool) or not isinstance(compress_level, int) or not 0 <= compress_level <= 9:
        raise ValueError(f"compress_level must be an integer 0-9, got {compress_level!r}")
    h, w = image.shape[:2]
    rows = np.ascontiguousarray(image).reshape(h, -1)
    filtered = np.empty((h, rows.shape[1] + 1), dtype=np.uint8)
    filtered[:, 0] = _PNG_FILTER_UP
    filtered[0, 1:] = rows[0]  # the row above the first is zeros
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256, as the filter is defined
    colour_type = 0 if image.ndim == 2 else 2  # grey or RGB
    header = struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0)  # 8 bits, deflate, filter set 0, no interlace
    return b"".join((_PNG_SIGNATURE, _png_chunk(b"IHDR", header),
                     _png_chunk(b"IDAT", zlib.compress(filtered.tobytes(), compress_level)), _png_chunk(b"IEND", b"")))


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    """A PNG chunk: length, type, data, and the CRC-32 of type and data."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))
