"""Read state dicts from ``.pt`` / ``.pth`` (``torch.load(weights_only=True)``) or ``.safetensors`` files and
load them strictly, with an error that says exactly which keys and shapes do not fit.

Run folders of ``mestereo train`` are read here too, so that loading a run's weights needs no training
code: ``checkpoints/latest.json`` names the newest ``step_*.safetensors`` / ``step_*.state.pt`` pair with
the SHA-256 of every kept file; :func:`latest` finds the newest pair whose sums match.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Mapping
from os import PathLike
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import load_file
from torch import nn

from mestereo._checks import state_dict_mismatch

TORCH_SUFFIXES = (".pt", ".pth", ".ckpt", ".bin")
SAFETENSORS_SUFFIXES = (".safetensors",)


def read_state_dict(path: str | PathLike) -> dict[str, torch.Tensor]:
    """The tensors stored in a checkpoint file, on the CPU.

    A MiDaS training checkpoint wraps the weights as ``{"model": ..., "optimizer": ...}``; such a
    wrapping (``model`` or ``state_dict`` next to other entries) is unwrapped.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: unknown suffix, a file that cannot be read, or one that holds no state dict.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint file not found: {path}")
    suffix = path.suffix.lower()
    if suffix in SAFETENSORS_SUFFIXES:
        try:
            state = load_file(str(path), device="cpu")
        except Exception as err:  # safetensors raises its own error types for corrupt headers
            raise ValueError(f"cannot read safetensors checkpoint {path}: {err}") from err
    elif suffix in TORCH_SUFFIXES:
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as err:  # torch.load raises many types (pickle, zip, unsupported global)
            raise ValueError(f"cannot read torch checkpoint {path}: {err}") from err
    else:
        known = ", ".join(SAFETENSORS_SUFFIXES + TORCH_SUFFIXES)
        raise ValueError(f"checkpoint {path} has unknown suffix {suffix!r}; expected one of {known}")
    return _unwrap(state, path)


def _unwrap(state: object, path: Path) -> dict[str, torch.Tensor]:
    if isinstance(state, Mapping) and not all(isinstance(v, torch.Tensor) for v in state.values()):
        for key in ("model", "state_dict"):
            if isinstance(state.get(key), Mapping):
                state = state[key]
                break
    if not isinstance(state, Mapping) or not state or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise ValueError(f"checkpoint {path} does not hold a state dict (a mapping of names to tensors)")
    return dict(state)


def load_state_dict_strict(
    module: nn.Module, state: Mapping[str, torch.Tensor], source: str = "checkpoint", assign: bool = False
) -> None:
    """``module.load_state_dict(state, strict=True)`` with one readable error for every mismatch.

    ``assign=True`` makes the module take the checkpoint's tensors (for a module built on the meta
    device); every parameter and buffer must then come from ``state``.

    Raises:
        ValueError: listing missing keys, unexpected keys and keys whose shapes differ.
    """
    missing, unexpected, shapes = state_dict_mismatch(module.state_dict(), state)
    # Older checkpoints may lack BatchNorm's step counter; torch fills it in, so it is not an error.
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    wrong_shape = [f"{k}: checkpoint {have} vs model {want}" for k, have, want in shapes]
    if missing or unexpected or wrong_shape:
        parts = [f"{source} does not fit {type(module).__name__}:"]
        listings = (("missing keys", missing), ("unexpected keys", unexpected), ("shape mismatches", wrong_shape))
        for title, items in listings:
            if items:
                parts.append(f"  {len(items)} {title}: " + _listing(items))
        raise ValueError("\n".join(parts))
    module.load_state_dict(state, strict=False, assign=assign)
    left_on_meta = [name for name, t in module.state_dict().items() if t.is_meta]
    if left_on_meta:
        raise ValueError(f"{source} leaves {len(left_on_meta)} tensors unset: " + _listing(left_on_meta))


def _listing(items: list[str], limit: int = 20) -> str:
    shown = ", ".join(items[:limit])
    return shown if len(items) <= limit else f"{shown}, ... ({len(items) - limit} more)"


FOLDER = "checkpoints"
LATEST = "latest.json"


class CheckpointMismatch(ValueError):
    """A checkpoint that was made with another configuration than the run that loads it."""


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read (truncated, empty, damaged, not a checkpoint)."""


def sha256(path: Path) -> str:
    """The SHA-256 of a file, in hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _read_pointer(pointer: Path) -> dict:
    try:
        info = json.loads(pointer.read_text())
        int(info["step"]), str(info["weights"]), str(info["state"])
    except (ValueError, KeyError, TypeError) as error:
        raise CheckpointError(f"{pointer}: not a checkpoint pointer ({type(error).__name__}: {error}); "
                              "it should name the newest step_*.safetensors and step_*.state.pt") from None
    return info


def _damage(folder: Path, names: tuple[str, str], sums: Mapping[str, str]) -> str | None:
    """Why a checkpoint's files cannot be trusted, or ``None`` when they match their recorded sums."""
    for name in names:
        path = folder / name
        if not path.is_file():
            return f"{path} is missing"
        if path.stat().st_size == 0:
            return f"{path} is empty"
        if name in sums and sha256(path) != sums[name]:
            return f"{path} does not match its SHA-256 in {LATEST} (truncated or damaged)"
    return None


def latest(run_dir: str | Path) -> tuple[Path, Path, int]:
    """The newest complete checkpoint of a run folder: ``(weights, state, step)``.

    Raises:
        FileNotFoundError: the folder has no checkpoint.
    """
    folder = Path(run_dir) / FOLDER
    pointer = folder / LATEST
    if not pointer.is_file():
        raise FileNotFoundError(f"{run_dir}: no checkpoint to resume from ({FOLDER}/{LATEST} is missing)")
    info = _read_pointer(pointer)
    sums = info.get("sha256") or {}
    newest = (str(info["weights"]), str(info["state"]))
    damage = _damage(folder, newest, sums)
    if damage is None:
        return folder / newest[0], folder / newest[1], int(info["step"])
    # the newest is damaged: the previous complete checkpoint whose sums still match
    for weights in sorted((n for n in sums if n.endswith(".safetensors") and n != newest[0]), reverse=True):
        pair = (weights, weights[: -len(".safetensors")] + ".state.pt")
        if pair[1] in sums and _damage(folder, pair, sums) is None:
            step = int(weights[len("step_"): -len(".safetensors")])
            warnings.warn(f"{damage}: resuming from the previous checkpoint, step {step}", stacklevel=2)
            return folder / pair[0], folder / pair[1], step
    raise CheckpointError(f"{damage}, and no earlier complete checkpoint is left")


def read_identity(weights: str | Path) -> dict:
    """The config identity stored in a checkpoint's safetensors metadata."""
    try:
        with safe_open(str(weights), framework="pt") as f:
            meta = f.metadata() or {}
    except Exception as error:  # safetensors' own error type on a truncated or foreign file
        raise CheckpointError(f"{weights}: not a readable safetensors file ({one_line(error)})") from None
    if "identity" not in meta:
        raise CheckpointMismatch(f"{weights}: not a mestereo training checkpoint (no config in its metadata)")
    return json.loads(meta["identity"])


def one_line(error: BaseException) -> str:
    return " ".join(str(error).split())[:200] or type(error).__name__
