"""Radiance RGBE files (``.hdr``, ``.pic``): the HDR image format most HDR tools read and write.

A file is a text header (``#?RADIANCE``, ``FORMAT=32-bit_rle_rgbe``, optional ``EXPOSURE=``
lines, a blank line), a resolution line ``-Y H +X W`` and H scanlines of W pixels of 4 bytes:
red, green, blue mantissas and a shared exponent ``e``; a pixel decodes as
``(m + 0.5) 2^(e - 136)`` (``e = 0``: black). Scanlines 8 to 32767 pixels wide are run-length
encoded per component (the "new" RLE: a ``2 2 W/256 W%256`` marker, then runs ``128 + n, byte``
and literals ``n, n bytes``); other widths are stored flat.

Encoding follows Radiance: the largest channel's exponent, mantissas truncated, so a value's
error is at most half a mantissa step, ``max(R, G, B) / 256``. OpenCV decodes without the half
step (``m 2^(e - 136)``), so it reads our files within one step, ``max(R, G, B) / 128``. Values of
2^127 (about 1.7e38) and more do not fit the exponent byte and are refused, not stored as black.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import torch

from mestereo._checks import check_float, check_shape, check_tensor

_MIN_RUN = 4  # shorter runs cost more as a run packet than as literals
_RESOLUTION = re.compile(rb"-Y\s+(\d+)\s+\+X\s+(\d+)")
RGBE_LIMIT = 2.0**127
"""Radiance values from here on do not fit RGBE: their exponent byte ``e + 128`` would overflow."""


class HDRFileError(ValueError):
    """An HDR image file (``.hdr``, ``.exr``) that cannot be read; the message names the file and the fault."""


def _check_storable(values: np.ndarray, name: str) -> None:
    """Finite values in [0, 2^127), what RGBE can store; anything else would be stored as black or garbage."""
    if values.size and not (np.isfinite(values).all() and values.min() >= 0 and values.max() < RGBE_LIMIT):
        raise ValueError(f"{name} must hold finite values in [0, 2^127): RGBE stores values below 2^127 = "
                         f"{RGBE_LIMIT:.6g} only, got range [{values.min():.4g}, {values.max():.4g}]")


def float_to_rgbe(rgb: np.ndarray) -> np.ndarray:
    """``(..., 3)`` float radiance in [0, 2^127) -> ``(..., 4)`` uint8 RGBE (Radiance's encoding).

    Raises:
        ValueError: values that are not finite, negative, or 2^127 (about 1.7e38) and more.

    Example:
        >>> float_to_rgbe(np.array([[1.0, 0.5, 0.0]])).tolist()
        [[128, 64, 0, 129]]
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    _check_storable(rgb, "rgb")
    top = rgb.max(axis=-1)
    mant, exp = np.frexp(top)  # top = mant 2^exp, mant in [0.5, 1)
    scale = np.divide(mant * 256.0, top, out=np.zeros_like(top), where=top > 0)
    out = np.zeros(rgb.shape[:-1] + (4,), dtype=np.uint8)
    lit = top >= 1e-32  # Radiance's cut: smaller values are stored as black
    out[..., :3] = np.where(lit[..., None], np.minimum(rgb * scale[..., None], 255.0), 0).astype(np.uint8)
    out[..., 3] = np.where(lit, exp + 128, 0).astype(np.uint8)
    return out


def rgbe_to_float(rgbe: np.ndarray) -> np.ndarray:
    """``(..., 4)`` uint8 RGBE -> ``(..., 3)`` float32 radiance (mantissa + 0.5, Radiance's decoding).

    Example:
        >>> rgbe_to_float(np.array([[128, 64, 0, 129]], dtype=np.uint8)).tolist()
        [[1.00390625, 0.50390625, 0.00390625]]
    """
    rgbe = np.asarray(rgbe, dtype=np.uint8)
    exp = rgbe[..., 3].astype(np.int32)
    scale = np.where(exp > 0, np.ldexp(1.0, exp - 136), 0.0)
    return ((rgbe[..., :3].astype(np.float64) + 0.5) * scale[..., None]).astype(np.float32)


def _literals(values: np.ndarray, start: int, stop: int, out: bytearray) -> None:
    for at in range(start, stop, 128):
        chunk = values[at : min(at + 128, stop)]
        out.append(chunk.size)
        out += chunk.tobytes()


def _rle_component(values: np.ndarray) -> bytes:
    """One scanline component as runs (>= 4 equal bytes) and literals, each packet at most 127 / 128 long."""
    starts = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
    lengths = np.diff(np.r_[starts, values.size])
    long = lengths >= _MIN_RUN
    out = bytearray()
    literal_from = 0
    for start, length in zip(starts[long].tolist(), lengths[long].tolist()):
        _literals(values, literal_from, start, out)
        literal_from = start + length
        value = int(values[start])
        while length > 0:
            run = min(length, 127)
            if run < _MIN_RUN:  # a leftover too short to pay for a run packet
                out.append(run)
                out += bytes([value]) * run
            else:
                out += bytes([128 + run, value])
            length -= run
    _literals(values, literal_from, values.size, out)
    return bytes(out)


def _encode_pixels(rgbe: np.ndarray) -> bytes:
    height, width, _ = rgbe.shape
    if not 8 <= width <= 0x7FFF:
        return rgbe.tobytes()
    marker = bytes([2, 2, width >> 8, width & 0xFF])
    lines = []
    for row in rgbe:
        lines.append(marker)
        lines.extend(_rle_component(np.ascontiguousarray(row[:, c])) for c in range(4))
    return b"".join(lines)


def write_hdr(path: str | Path, radiance: torch.Tensor) -> Path:
    """Write ``(3, H, W)`` linear RGB radiance as a run-length encoded Radiance ``.hdr`` file.

    Raises:
        ValueError: radiance that RGBE cannot store: not finite, negative, or 2^127 (about 1.7e38) and
            more (the exponent byte would overflow); wrong shape.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "x.hdr")
        >>> _ = write_hdr(f, torch.full((3, 2, 9), 2.0))
        >>> read_hdr(f)[:, 0, 0]
        tensor([2.0078, 2.0078, 2.0078])
    """
    check_tensor(radiance, "radiance")
    check_float(radiance, "radiance")
    check_shape(radiance, "radiance", "3,H,W")
    path = Path(path)
    array = radiance.detach().cpu().double().permute(1, 2, 0).numpy()
    _check_storable(array, "radiance")
    height, width = array.shape[:2]
    header = b"#?RADIANCE\n# written by mestereo\nFORMAT=32-bit_rle_rgbe\n\n" + f"-Y {height} +X {width}\n".encode()
    path.write_bytes(header + _encode_pixels(float_to_rgbe(array)))
    return path


def _parse_header(data: bytes, path: Path) -> tuple[int, int, float, int]:
    """(height, width, exposure, offset of the pixels)."""
    if not (data.startswith(b"#?") or data.startswith(b"FORMAT=")):
        raise HDRFileError(f"{path}: not a Radiance .hdr file (no '#?' signature)")
    exposure, at = 1.0, 0
    while True:
        end = data.find(b"\n", at)
        if end < 0:
            raise HDRFileError(f"{path}: truncated header (no blank line before the resolution)")
        line, at = data[at:end].rstrip(b"\r"), end + 1  # CR LF line ends are read, as Radiance reads them
        if not line:
            break
        if line.startswith(b"FORMAT=") and line.strip() != b"FORMAT=32-bit_rle_rgbe":
            raise HDRFileError(f"{path}: unsupported pixel format {line[7:].decode(errors='replace')!r} "
                               "(only 32-bit_rle_rgbe)")
        if line.startswith(b"EXPOSURE="):
            text = line[9:].decode(errors="replace").strip()
            try:
                value = float(text)
            except ValueError:
                value = float("nan")
            if not (math.isfinite(value) and value > 0):  # the pixels are divided by it
                raise HDRFileError(f"{path}: bad header line EXPOSURE={text} (a number > 0 expected)")
            exposure *= value
    end = data.find(b"\n", at)
    match = _RESOLUTION.fullmatch(data[at:end].strip()) if end > 0 else None
    if match is None:
        raise HDRFileError(f"{path}: unsupported resolution line {data[at:end][:40]!r} "
                           "(only the standard '-Y H +X W' orientation)")
    height, width, at = int(match[1]), int(match[2]), end + 1
    # before allocating: even as the longest runs, each scanline takes some bytes
    line_bytes = 4 + 8 * -(-width // 127) if 8 <= width <= 0x7FFF else 4 * width
    if height * line_bytes > len(data) - at:
        raise HDRFileError(f"{path}: truncated pixel data or a wrong resolution line: {height} x {width} pixels "
                           f"take at least {height * line_bytes} bytes, {len(data) - at} follow")
    return height, width, exposure, at


def _decode_rle_line(data: memoryview, at: int, width: int, path: Path) -> tuple[np.ndarray, int]:
    line = np.empty((4, width), dtype=np.uint8)
    for c in range(4):
        x = 0
        while x < width:
            count = data[at]
            if count > 128:
                count -= 128
                if x + count > width:
                    raise HDRFileError(f"{path}: corrupt run-length data (run past the scanline)")
                line[c, x : x + count] = data[at + 1]
                at += 2
            else:
                if count == 0 or x + count > width:
                    raise HDRFileError(f"{path}: corrupt run-length data (bad literal count {count})")
                line[c, x : x + count] = np.frombuffer(data[at + 1 : at + 1 + count], dtype=np.uint8)
                at += 1 + count
            x += count
    return line.T, at


def read_hdr(path: str | Path) -> torch.Tensor:
    """Read a Radiance ``.hdr`` file (run-length encoded or flat) as ``(3, H, W)`` float32 linear RGB.

    ``EXPOSURE=`` header lines (a factor the pixels were multiplied by) are divided out. Header lines
    may end in CR LF, as Radiance allows.

    Raises:
        FileNotFoundError: no such file.
        HDRFileError: (a ``ValueError``) not an RGBE file, an unsupported orientation or format, an
            ``EXPOSURE=`` that is not a number > 0, corrupt or truncated pixel data (also a resolution
            that the file is too short to hold: checked before anything is allocated).

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "x.hdr")
        >>> _ = write_hdr(f, torch.rand(3, 5, 12))
        >>> read_hdr(f).shape
        torch.Size([3, 5, 12])
    """
    path = Path(path)
    data = path.read_bytes()
    height, width, exposure, at = _parse_header(data, path)
    view = memoryview(data)
    rgbe = np.empty((height, width, 4), dtype=np.uint8)
    try:
        for y in range(height):
            head = data[at : at + 4]
            if 8 <= width <= 0x7FFF and len(head) == 4 and head[0] == 2 and head[1] == 2 and head[2] < 128:
                if (head[2] << 8) | head[3] != width:
                    raise HDRFileError(f"{path}: scanline {y} claims width {(head[2] << 8) | head[3]}, not {width}")
                rgbe[y], at = _decode_rle_line(view, at + 4, width, path)
            else:  # flat pixels (old-style run-length packets are not supported)
                flat = np.frombuffer(data, dtype=np.uint8, count=4 * width, offset=at)
                rgbe[y] = flat.reshape(width, 4)
                at += 4 * width
    except (IndexError, ValueError) as err:
        if isinstance(err, HDRFileError):
            raise
        raise HDRFileError(f"{path}: truncated pixel data (scanline {y} of {height})") from None
    image = rgbe_to_float(rgbe)
    if exposure != 1.0:
        image = image / np.float32(exposure)
    return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))
