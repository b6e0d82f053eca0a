"""Image conversions shared by the library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

#: zlib level of every PNG written (0-9). PNG is lossless at any level; 1 writes a 741x500 photo in about a
#: quarter of the time of Pillow's default 6 for files about 8 % larger, and the apps write a dozen per frame.
PNG_COMPRESSION = 1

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
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim not in (2, 3) or (
            image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must be a uint8 (H, W) or (H, W, 3) array, got "
                         f"{getattr(image, 'dtype', type(image).__name__)} {getattr(image, 'shape', '')}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(image)).save(path, format="PNG", compress_level=compress_level)
    return path
