"""Training checkpoints: safetensors weights plus a training-state file, written atomically.

A run folder holds ``checkpoints/step_XXXXXXX.safetensors`` (the model's state dict; its metadata
records the model and fusion config it was trained with), ``checkpoints/step_XXXXXXX.state.pt``
(optimizer, scheduler, step, the RNG states of torch / numpy / python, the data order) and
``checkpoints/latest.json`` naming the newest complete pair, with the SHA-256 of every kept
checkpoint's files. Each file is written to a temporary name and moved into place with
``os.replace``, and ``latest.json`` last, so a run killed at any moment leaves a consistent latest
checkpoint. :func:`latest` checks the sums: a damaged newest checkpoint (truncated, emptied, a flipped
bit) falls back to the previous complete one with a warning, and with none left the error names the
broken file.
"""

from __future__ import annotations

import json
import os
import random
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import save_file
from torch import nn

from mestereo.models.checkpoint import (
    FOLDER,
    LATEST,
    CheckpointError,
    CheckpointMismatch,
    load_state_dict_strict,
    one_line,
    read_identity,
    read_state_dict,
    sha256,
)


def atomic_write(path: Path, write) -> None:
    """``write(tmp_path)``, then ``os.replace(tmp_path, path)``: ``path`` is either old or complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def rng_state() -> dict[str, Any]:
    """The random states of torch (CPU and every GPU), numpy and python."""
    np_state = np.random.get_state()
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "numpy": [np_state[0], torch.from_numpy(np_state[1].copy()), *np_state[2:]],
        "python": random.getstate(),
    }


def set_rng_state(state: Mapping[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    if state.get("cuda") and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    name, keys, *rest = state["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), *rest))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, Mapping):
        out: dict[str, Any] = {}
        for k, v in tree.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: tree}


def config_differences(saved: Mapping, current: Mapping) -> list[str]:
    """``"key: checkpoint X vs this run Y"`` for every leaf of two nested configs that differs."""
    a, b = _flat(saved), _flat(current)
    missing = object()
    return [
        f"{k}: checkpoint {a.get(k, '(absent)')!r} vs this run {b.get(k, '(absent)')!r}"
        for k in sorted(set(a) | set(b))
        if a.get(k, missing) != b.get(k, missing)
    ]


def step_name(step: int) -> str:
    return f"step_{step:07d}"


def save(run_dir: str | Path, step: int, model: nn.Module, state: Mapping[str, Any], identity: Mapping,
         keep: int = 2) -> Path:
    """Write the checkpoint of ``step`` into ``run_dir/checkpoints`` and point ``latest.json`` at it.

    Args:
        model: the (unwrapped) model; its state dict goes to safetensors.
        state: the training state (optimizer, scheduler, data order, ...), saved with ``torch.save``
            together with the RNG states and ``step``.
        identity: the config the weights belong to (model, fusion); stored in both files and checked
            when the checkpoint is loaded.
        keep: how many checkpoints to keep (older ones are deleted once the new one is in place).
    """
    folder = Path(run_dir) / FOLDER
    name = step_name(step)
    tensors = {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}
    meta = {"step": str(step), "identity": json.dumps(identity, sort_keys=True)}
    atomic_write(folder / f"{name}.safetensors", lambda p: save_file(tensors, str(p), metadata=meta))
    full = {**state, "step": step, "rng": rng_state(), "identity": dict(identity)}
    atomic_write(folder / f"{name}.state.pt", lambda p: torch.save(full, p))
    kept = sorted(folder.glob("step_*.safetensors"))
    drop = kept[:-keep] if keep > 0 else []
    sums = _previous_sums(folder)
    sums.update({f"{name}.safetensors": sha256(folder / f"{name}.safetensors"),
                 f"{name}.state.pt": sha256(folder / f"{name}.state.pt")})
    gone = {p.name for p in drop} | {p.name[: -len(".safetensors")] + ".state.pt" for p in drop}
    latest = {"step": step, "weights": f"{name}.safetensors", "state": f"{name}.state.pt",
              "sha256": {k: v for k, v in sorted(sums.items()) if k not in gone and (folder / k).is_file()}}
    atomic_write(folder / LATEST, lambda p: p.write_text(json.dumps(latest, indent=1) + "\n"))
    for old in drop:
        stem = old.name[: -len(".safetensors")]
        old.unlink(missing_ok=True)
        (folder / f"{stem}.state.pt").unlink(missing_ok=True)
    return folder / f"{name}.safetensors"


def _previous_sums(folder: Path) -> dict[str, str]:
    try:
        return dict(json.loads((folder / LATEST).read_text()).get("sha256", {}))
    except (OSError, ValueError, AttributeError):
        return {}


def check_identity(weights: str | Path, identity: Mapping) -> None:
    """Raise :class:`CheckpointMismatch` listing every config key where the checkpoint and the run differ.

    Only the sections the checkpoint records are compared: one written before a section was recorded (``data``
    and ``train`` came later than ``model`` and ``data_order``) is checked on what it holds.
    """
    saved = read_identity(weights)
    current = {k: v for k, v in json.loads(json.dumps(identity)).items() if k in saved}
    differences = config_differences(saved, current)
    if differences:
        raise CheckpointMismatch(
            f"{weights} was made with another configuration; {len(differences)} difference(s): "
            + "; ".join(differences)
        )


def load(weights: str | Path, state_file: str | Path, model: nn.Module, identity: Mapping) -> dict[str, Any]:
    """Check the checkpoint's config against ``identity`` (nothing is loaded when it differs), load the
    weights strictly into ``model`` and return the training state (RNG states not yet applied)."""
    check_identity(weights, identity)
    try:
        state = torch.load(state_file, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several kinds on a broken zip or pickle
        raise CheckpointError(f"{state_file}: not a readable training state ({one_line(error)})") from None
    load_state_dict_strict(model, read_state_dict(weights), source=str(weights))
    return state
