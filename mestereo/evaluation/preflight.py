"""Checks before a run starts: the device exists, the images are large enough for the method."""

from __future__ import annotations

import torch

from mestereo.errors import UserError

#: The narrowest (and lowest) image, in pixels, that the methods give a meaningful disparity on: the
#: shipped network sees 32 px blocks after padding, SGBM's smallest search range is 16 px.
MIN_SIDE = 16


def check_device(device: object) -> torch.device:
    """``device=`` as a :class:`torch.device` that this machine has, or a :class:`UserError` saying why not.

    Example:
        >>> check_device("cpu")
        device(type='cpu')
    """
    try:
        parsed = torch.device(str(device))
    except RuntimeError:
        raise UserError(f"device={device}: not a device name; give cpu, cuda, cuda:<index> or mps") from None
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            why = "this PyTorch is built without CUDA" if torch.version.cuda is None else "no CUDA GPU is visible"
            raise UserError(f"device={device}: {why}; use device=cpu")
        if parsed.index is not None and parsed.index >= torch.cuda.device_count():
            raise UserError(f"device={device}: there are {torch.cuda.device_count()} CUDA GPU(s), "
                            f"cuda:0..cuda:{torch.cuda.device_count() - 1}")
    if parsed.type == "mps" and not torch.backends.mps.is_available():
        raise UserError(f"device={device}: MPS is not available here; use device=cpu")
    return parsed


def check_image_size(height: int, width: int, name: object = "?") -> None:
    """A :class:`UserError` for images smaller than :data:`MIN_SIDE` pixels a side.

    Example:
        >>> check_image_size(48, 64)
        >>> check_image_size(1, 3, "tiny")
        Traceback (most recent call last):
          ...
        mestereo.errors.UserError: scene tiny: the images are 3x1 px; the method needs at least 16x16 px
    """
    if height < MIN_SIDE or width < MIN_SIDE:
        raise UserError(f"scene {name}: the images are {width}x{height} px; the method needs at least "
                        f"{MIN_SIDE}x{MIN_SIDE} px")
