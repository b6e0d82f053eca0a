"""Portable Float Map (PFM) files: the format of Middlebury and SceneFlow disparity maps.

A PFM file is an ASCII header ``PF`` (colour) or ``Pf`` (grey), the width and height, and a scale
whose sign gives the byte order (negative = little endian), each followed by white space; then
``width * height * channels`` 32-bit floats, rows stored from the bottom of the image to the top.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mestereo.data.errors import DataFileError, MissingDataError, problem

_WHITESPACE = b" \t\r\n"
_MAX_TOKEN = 64


def _token(data: bytes, pos: int, path: Path, what: str) -> tuple[bytes, int]:
    """The next white-space separated header token and the position just after it."""
    while pos < len(data) and data[pos] in _WHITESPACE:
        pos += 1
    end = pos
    while end < len(data) and data[end] not in _WHITESPACE and end - pos <= _MAX_TOKEN:
        end += 1
    if end == pos or end >= len(data) or end - pos > _MAX_TOKEN:
        raise DataFileError(problem(path, f"bad PFM header: no {what}"))
    return data[pos:end], end


def read_pfm(path: str | Path) -> np.ndarray:
    """Read a PFM file into a float32 array, top row first.

    Args:
        path: the ``.pfm`` file.

    Returns:
        ``(H, W)`` for a grey (``Pf``) file, ``(H, W, 3)`` for a colour (``PF``) one; values as
        stored (``inf`` stays ``inf``: Middlebury writes it for unknown disparities).

    Raises:
        MissingDataError: the file does not exist.
        DataFileError: bad header, truncated payload or a payload size that does not match the header.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "d.pfm")
        >>> write_pfm(f, np.arange(6, dtype=np.float32).reshape(2, 3))
        >>> read_pfm(f)
        array([[0., 1., 2.],
               [3., 4., 5.]], dtype=float32)
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MissingDataError(problem(path, "missing PFM file")) from None
    except OSError as err:
        raise DataFileError(problem(path, f"cannot read PFM file ({err.strerror})")) from None

    magic, pos = _token(data, 0, path, "PF/Pf identifier")
    if magic not in (b"PF", b"Pf"):
        raise DataFileError(problem(path, f"bad PFM header: identifier {magic[:8]!r} is neither PF nor Pf"))
    channels = 3 if magic == b"PF" else 1
    fields = []
    for what in ("width", "height", "scale"):
        token, pos = _token(data, pos, path, what)
        fields.append((what, token))
    try:
        width, height = int(fields[0][1]), int(fields[1][1])
        scale = float(fields[2][1])
    except ValueError:
        shown = " ".join(t.decode("ascii", "replace") for _, t in fields)
        raise DataFileError(problem(path, f"bad PFM header: width height scale = {shown!r}")) from None
    if width < 1 or height < 1 or scale == 0 or not np.isfinite(scale):
        raise DataFileError(problem(path, f"bad PFM header: width={width} height={height} scale={scale}"))
    expected = width * height * channels * 4
    # exactly one white-space byte ends the header; a writer with Windows line ends puts two
    end = 2 if data[pos : pos + 2] == b"\r\n" and len(data) - pos - 2 == expected else 1
    payload = memoryview(data)[pos + end :]

    if len(payload) < expected:
        raise DataFileError(
            problem(path, f"truncated PFM: {len(payload)} bytes of data, {expected} expected for "
                          f"{width}x{height}x{channels}")
        )
    if len(payload) > expected:
        raise DataFileError(
            problem(path, f"PFM payload of {len(payload)} bytes does not match the header's "
                          f"{width}x{height}x{channels} ({expected} bytes)")
        )
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    shape = (height, width, 3) if channels == 3 else (height, width)
    array = np.frombuffer(payload, dtype=dtype).reshape(shape)
    return np.ascontiguousarray(array[::-1], dtype=np.float32)


def _disparity_like(values: np.ndarray) -> float:
    """The share of ``values`` that can be disparities in pixels: 0, inf (unknown) or 1e-3 to 1e5. Floats read in
    the wrong byte order are half negative and of any magnitude: a few percent pass."""
    v = values.astype(np.float64)
    return float(((v == 0) | np.isposinf(v) | ((v >= 1e-3) & (v <= 1e5))).mean())


def read_disparity_pfm(path: str | Path, size: tuple[int, int] | None = None):
    """A grey PFM disparity map as a float32 tensor ``(1, H, W)``, non-finite values (``inf``) as NaN.

    ``size`` = ``(H, W)`` of the images it belongs to; a map of another shape is an error naming the file, and
    so is one whose values are disparities only when read in the other byte order (a wrong scale sign).
    """
    disparity = read_pfm(path)
    if disparity.ndim != 2 or (size is not None and disparity.shape != tuple(size)):
        expected = "a grey (H, W) map" if size is None else f"a grey {tuple(size)} map like the images"
        raise DataFileError(problem(path, f"disparity of shape {disparity.shape}, expected {expected}"))
    if _disparity_like(disparity) < 0.5 and _disparity_like(disparity.byteswap()) > 0.9:
        raise DataFileError(problem(path, "its values read as disparities only in the other byte order: the sign "
                                          "of the header's scale is wrong (negative = little-endian)"))
    disparity = np.where(np.isfinite(disparity), disparity, np.nan).astype(np.float32)
    return torch.from_numpy(disparity)[None]


def write_pfm(path: str | Path, array, little_endian: bool = True) -> None:
    """Write a float array as a PFM file (rows bottom-to-top, as the format stores them).

    Args:
        path: destination file; its folder must exist.
        array: ``(H, W)`` (written as grey ``Pf``) or ``(H, W, 3)`` (colour ``PF``), any real dtype;
            a ``torch.Tensor`` is accepted. ``inf`` and ``nan`` are written as they are.
        little_endian: byte order of the floats (the header's scale is ``-1.0`` for little endian,
            ``1.0`` for big endian).

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "c.pfm")
        >>> write_pfm(f, np.zeros((4, 5, 3)), little_endian=False)
        >>> read_pfm(f).shape
        (4, 5, 3)
    """
    if hasattr(array, "detach"):
        array = array.detach().cpu().numpy()
    array = np.asarray(array)
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] == 3)) or min(array.shape[:2]) < 1:
        raise ValueError(f"array must have shape (H, W) or (H, W, 3), got {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise TypeError(f"array must hold real numbers, got dtype {array.dtype}")
    height, width = array.shape[:2]
    magic = "PF" if array.ndim == 3 else "Pf"
    header = f"{magic}\n{width} {height}\n{-1.0 if little_endian else 1.0}\n".encode("ascii")
    payload = np.ascontiguousarray(array[::-1], dtype="<f4" if little_endian else ">f4").tobytes()
    Path(path).write_bytes(header + payload)
