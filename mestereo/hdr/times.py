"""Exposure times of a bracket: from the files' EXIF, from an ``exposures.txt``, or from exposure values.

The merges need, per exposure, the factor that scales scene radiance into the recorded signal.
For real captures that is the exposure time, corrected for aperture and ISO when they change
across the bracket: ``t_j (ISO_j / ISO_0) (F_0 / F_j)^2`` (seconds when only the time changes).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path

import torch
from PIL import Image

EXIF_IFD = 0x8769
EXPOSURE_TIME, F_NUMBER, ISO_SPEED = 0x829A, 0x829D, 0x8827
TIMES_FILE = "exposures.txt"
#: The exposure times an ``exposures.txt`` may give, in seconds: beyond them a value is a typing mistake (a radiance
#: of 1e300 overflows), not a capture.
MIN_TIME, MAX_TIME = 1e-7, 1e5


def exif_exposure(path: str | Path) -> dict | None:
    """``{"time": s, "f_number": ..., "iso": ...}`` from an image's EXIF (Pillow), or ``None`` without an exposure time.

    ``f_number`` and ``iso`` are ``None`` when the file does not give them.
    """
    with Image.open(path) as image:
        exif = image.getexif()
    tags = dict(exif.get_ifd(EXIF_IFD)) if exif else {}
    tags.update({k: v for k, v in exif.items() if k in (EXPOSURE_TIME, F_NUMBER, ISO_SPEED)} if exif else {})
    if EXPOSURE_TIME not in tags or not float(tags[EXPOSURE_TIME]) > 0:
        return None
    iso = tags.get(ISO_SPEED)
    if isinstance(iso, (tuple, list)):
        iso = iso[0] if iso else None
    f_number = tags.get(F_NUMBER)
    return {
        "time": float(tags[EXPOSURE_TIME]),
        "f_number": float(f_number) if f_number and float(f_number) > 0 else None,
        "iso": float(iso) if iso and float(iso) > 0 else None,
    }


def _relative(exifs: list[dict]) -> list[float]:
    f0, iso0 = exifs[0]["f_number"], exifs[0]["iso"]
    times = []
    for e in exifs:
        t = e["time"]
        if f0 and e["f_number"]:
            t *= (f0 / e["f_number"]) ** 2
        if iso0 and e["iso"]:
            t *= e["iso"] / iso0
        times.append(t)
    return times


def read_times_file(path: str | Path, names: Sequence[str] | None = None) -> list[float]:
    """Exposure times from a text file: one per line, ``seconds`` or ``name seconds`` (``1/250`` works; ``#`` comments).

    With ``names`` (the image file names) and ``name seconds`` lines, the times come in the order of ``names``.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "exposures.txt")
        >>> _ = open(f, "w").write("b.png 1/4\\na.png 0.5\\n")
        >>> read_times_file(f, ["a.png", "b.png"])
        [0.5, 0.25]
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (one exposure time per line)") from None
    entries = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if not line:
            continue
        try:
            value = float(Fraction(line[-1]))
        except (ValueError, ZeroDivisionError, OverflowError):
            raise ValueError(f"{path}:{number}: not an exposure time: {raw.strip()!r}") from None
        if not value > 0:
            raise ValueError(f"{path}:{number}: exposure time must be > 0, got {value}")
        if not MIN_TIME <= value <= MAX_TIME:
            raise ValueError(f"{path}:{number}: exposure time {value:g} s is outside {MIN_TIME:g}-{MAX_TIME:g} s")
        entries.append((line[0] if len(line) > 1 else None, value))
    if names is not None and entries and all(name is not None for name, _ in entries):
        by_name = dict(entries)
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ValueError(f"{path}: no exposure time for {', '.join(missing)}")
        return [by_name[n] for n in names]
    if names is not None and len(entries) != len(names):
        raise ValueError(f"{path}: {len(entries)} exposure times for {len(names)} images")
    return [value for _, value in entries]


def capture_times(paths: Sequence[str | Path]) -> torch.Tensor | None:
    """Exposure times ``(N,)`` float64 of one view's bracket: EXIF of every file, else an ``exposures.txt``.

    The text file is looked for beside the images, then one folder up (beside ``left/`` and
    ``right/``). ``None`` when neither gives all N times.
    """
    paths = [Path(p) for p in paths]
    exifs = [exif_exposure(p) for p in paths]
    if all(e is not None for e in exifs):
        return torch.tensor(_relative(exifs), dtype=torch.float64)
    for folder in (paths[0].parent, paths[0].parent.parent):
        if (folder / TIMES_FILE).is_file():
            return torch.tensor(read_times_file(folder / TIMES_FILE, [p.name for p in paths]), dtype=torch.float64)
    if any(e is not None for e in exifs):  # a bracket partly tagged: say why no time is taken from it
        untagged = [p.name for p, e in zip(paths, exifs, strict=True) if e is None]
        logging.getLogger(__name__).warning(
            "%s: %d of %d images have no EXIF exposure time (%s), and there is no %s: no exposure times, so no "
            "radiance map", paths[0].parent, len(untagged), len(paths), ", ".join(untagged), TIMES_FILE)
    return None


def times_from_evs(evs: Sequence[float] | torch.Tensor) -> torch.Tensor:
    """Relative exposure times ``2^EV`` (EV 0 = 1 s) ``(N,)`` float64.

    Example:
        >>> times_from_evs([-2.0, 0.0, 2.0])
        tensor([0.2500, 1.0000, 4.0000], dtype=torch.float64)
    """
    return torch.exp2(torch.as_tensor(evs, dtype=torch.float64))


def item_times(item: Mapping) -> torch.Tensor:
    """An item's exposure times ``(N,)``: its ``times``, else ``2^EV`` of its ``evs``."""
    if item.get("times") is not None:
        return torch.as_tensor(item["times"], dtype=torch.float64)
    if item.get("evs") is not None:
        return times_from_evs(item["evs"])
    raise ValueError("item has neither 'times' nor 'evs': give the exposure times (EXIF, exposures.txt) "
                     "or the exposure values")
