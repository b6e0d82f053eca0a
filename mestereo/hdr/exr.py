"""OpenEXR files (``.exr``, half or float RGB) through the ``openexr`` package (``pip install "mestereo[hdr]"``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mestereo._checks import check_float, check_range, check_shape, check_tensor
from mestereo.hdr.rgbe import HDRFileError

MISSING = 'OpenEXR files need the openexr package: pip install "mestereo[hdr]" (or pip install openexr)'


def _openexr():
    try:
        import OpenEXR
    except ImportError:
        raise ImportError(MISSING) from None
    return OpenEXR


def have_openexr() -> bool:
    """Whether ``.exr`` files can be written and read here."""
    try:
        _openexr()
    except ImportError:
        return False
    return True


def write_exr(path: str | Path, radiance: torch.Tensor, half: bool = True) -> Path:
    """Write ``(3, H, W)`` linear RGB radiance (finite, >= 0) as a ZIP-compressed OpenEXR file.

    Args:
        half: 16-bit half floats (the usual for images; values above 65504 become inf), else 32-bit.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "x.exr")
        >>> _ = write_exr(f, torch.full((3, 2, 4), 0.5))  # doctest: +SKIP
        >>> read_exr(f)[:, 0, 0]  # doctest: +SKIP
        tensor([0.5000, 0.5000, 0.5000])
    """
    check_tensor(radiance, "radiance")
    check_float(radiance, "radiance")
    check_shape(radiance, "radiance", "3,H,W")
    check_range(radiance, "radiance", 0.0, float("inf"))
    exr = _openexr()
    rgb = radiance.detach().cpu().permute(1, 2, 0).numpy().astype(np.float16 if half else np.float32)
    header = {"compression": exr.ZIP_COMPRESSION, "type": exr.scanlineimage}
    path = Path(path)
    with exr.File(header, {"RGB": np.ascontiguousarray(rgb)}) as f:
        f.write(str(path))
    return path


def read_exr(path: str | Path) -> torch.Tensor:
    """Read the R, G, B channels of an OpenEXR file as ``(3, H, W)`` float32.

    Raises:
        ImportError: the ``openexr`` package is missing (the message says how to install it).
        FileNotFoundError: no such file.
        HDRFileError: (a ``ValueError`` naming the file) not an OpenEXR file, damaged, or no R, G, B channels.
    """
    exr = _openexr()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        with exr.File(str(path), separate_channels=True) as f:
            channels = {name: ch.pixels for name, ch in f.channels().items()}
    except (RuntimeError, ValueError) as error:  # the openexr package's, naming no file or no fault
        raise HDRFileError(f"{path}: not a readable OpenEXR file (damaged, truncated or another format)") from error
    missing = [c for c in "RGB" if c not in channels]
    if missing:
        raise HDRFileError(f"{path}: no {', '.join(missing)} channel (has {', '.join(sorted(channels))})")
    rgb = np.stack([np.asarray(channels[c], dtype=np.float32) for c in "RGB"])
    return torch.from_numpy(rgb)
