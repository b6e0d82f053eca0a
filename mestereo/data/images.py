"""Reading images and 8-bit disparity maps from disk into float arrays, with errors that name the file."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from skimage import io

from mestereo.data.errors import DataFileError, MissingDataError, problem

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".ppm", ".pgm")


def _imread(path: Path) -> np.ndarray:
    if not path.is_file():
        raise MissingDataError(problem(path, "missing image file"))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # imageio warns about odd chunks; a failure still raises
            array = np.asarray(io.imread(path))
    except Exception as err:  # imageio/PIL raise many types for a corrupt file
        raise DataFileError(problem(path, f"unreadable image ({type(err).__name__}: {err})")) from None
    if array.ndim not in (2, 3) or array.size == 0:
        raise DataFileError(problem(path, f"unreadable image (array of shape {array.shape})"))
    return array


def _to_unit_float(array: np.ndarray, path: Path) -> np.ndarray:
    if array.dtype == np.uint8:
        return array.astype(np.float32) / 255.0
    if array.dtype == np.uint16:
        return array.astype(np.float32) / 65535.0
    if array.dtype == bool:
        return array.astype(np.float32)
    if np.issubdtype(array.dtype, np.floating):
        outside = float(np.mean((array < 0) | (array > 1)))
        if outside > 0:  # linear or HDR data: what lies beyond [0, 1] is lost, and the user should know
            logging.getLogger(__name__).warning("%s: %.1f %% of the float values lie outside [0, 1] and are clipped "
                                                "(the images must be display-referred, in [0, 1])", path, 100 * outside)
        return np.clip(array.astype(np.float32), 0.0, 1.0)
    raise DataFileError(problem(path, f"unsupported image dtype {array.dtype}"))


def _cmyk_as_rgb(path: Path) -> np.ndarray | None:
    """The file as RGB when it is a CMYK image (a print JPEG or TIFF), whose four channels are not RGBA."""
    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB")) if image.mode == "CMYK" else None
    except Exception:  # not a file Pillow reads: it was decoded otherwise, and has no CMYK mode to undo
        return None


def read_image(path: str | Path) -> torch.Tensor:
    """An RGB image file as a float32 tensor ``(3, H, W)`` in [0, 1].

    8-bit and 16-bit files are scaled by 255 and 65535; grey images are repeated over the three
    channels, an alpha channel is dropped and a CMYK file is converted to RGB (by Pillow). Float files
    are clipped to [0, 1], with a warning when any value lies outside.

    Raises:
        MissingDataError: the file does not exist.
        DataFileError: the file cannot be decoded as an image.

    Example:
        >>> import tempfile, os
        >>> from skimage import io
        >>> f = os.path.join(tempfile.mkdtemp(), "grey.png")
        >>> io.imsave(f, np.full((4, 6), 255, dtype=np.uint8), check_contrast=False)
        >>> read_image(f).shape
        torch.Size([3, 4, 6])
    """
    path = Path(path)
    array = _imread(path)
    if array.ndim == 3 and array.shape[2] == 4:
        cmyk = _cmyk_as_rgb(path)
        array = array if cmyk is None else cmyk
    if array.ndim == 3 and array.shape[2] in (1, 2):  # grey (+ alpha)
        array = array[..., 0]
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=2)
    if array.shape[2] < 3:
        raise DataFileError(problem(path, f"unsupported channel count {array.shape[2]}"))
    image = _to_unit_float(array[..., :3], path)
    return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))


def read_disparity_png(path: str | Path, factor: float) -> torch.Tensor:
    """An 8-bit disparity map (Middlebury 2005/2006 ``disp1.png``) as float32 ``(1, H, W)``.

    Stored value ``v`` means disparity ``v / factor``; ``v = 0`` means unknown and becomes NaN.

    Example:
        >>> import tempfile, os
        >>> from skimage import io
        >>> f = os.path.join(tempfile.mkdtemp(), "disp1.png")
        >>> io.imsave(f, np.array([[0, 30], [60, 90]], dtype=np.uint8), check_contrast=False)
        >>> read_disparity_png(f, factor=3)
        tensor([[[nan, 10.],
                 [20., 30.]]])
    """
    path = Path(path)
    array = _imread(path)
    if array.ndim == 3:
        if not all(np.array_equal(array[..., 0], array[..., c]) for c in range(1, min(3, array.shape[2]))):
            raise DataFileError(problem(path, "a disparity PNG must be grey, this one has colour"))
        array = array[..., 0]
    if not np.issubdtype(array.dtype, np.integer):
        raise DataFileError(problem(path, f"a disparity PNG must hold integers, got {array.dtype}"))
    if array.dtype != np.uint8:  # another format (e.g. 16-bit KITTI-style): read as 8-bit it is off by 256x
        raise DataFileError(problem(path, f"a Middlebury 2005/2006 disparity PNG is 8-bit (factor x disparity), "
                                          f"this one holds {array.dtype} values"))
    disparity = array.astype(np.float32) / float(factor)
    disparity[array == 0] = np.nan
    return torch.from_numpy(disparity)[None]


def check_same_size(images: list[torch.Tensor], paths: list[Path]) -> None:
    """Every image must have the size of the first; the error names the first file that differs."""
    height, width = images[0].shape[-2:]
    for image, path in zip(images[1:], paths[1:]):
        if tuple(image.shape[-2:]) != (height, width):
            h, w = image.shape[-2:]
            raise DataFileError(
                problem(path, f"image size {w}x{h} differs from {width}x{height} of {paths[0]}")
            )
