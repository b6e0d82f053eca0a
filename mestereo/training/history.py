"""A run folder's history: every chunk of training (its command, steps, times and machine) in ``chunks.json``.

A long training runs in chunks that each stop on ``train.max_minutes`` and continue with
``train.resume``; the exported weights carry this list, so that they say exactly how they were made.
"""

from __future__ import annotations

import json
import os
import platform
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import torch

CHUNKS = "chunks.json"
INIT = "init.json"  # what train.init started the run from (mestereo.training.warm_start)


def machine() -> dict[str, Any]:
    """What the run ran on: the processor, its cores, the accelerator (if any), torch's version and threads."""
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
    }
    if torch.cuda.is_available():
        info["cuda_device"] = torch.cuda.get_device_name(0)
    return info


def read_chunks(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The chunks recorded in ``run_dir`` (an empty list when none were)."""
    path = Path(run_dir) / CHUNKS
    return json.loads(path.read_text()) if path.is_file() else []


def write_init(run_dir: str | os.PathLike, record: dict[str, Any]) -> None:
    """Keep the record of the weights a run started from (``train.init``) in ``run_dir``."""
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    _write_json(Path(run_dir) / INIT, record)


def read_init(run_dir: str | os.PathLike) -> dict[str, Any] | None:
    """The record :func:`write_init` kept in ``run_dir`` (``None`` for a run that started untrained)."""
    path = Path(run_dir) / INIT
    return json.loads(path.read_text()) if path.is_file() else None


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def start_chunk(run_dir: str | os.PathLike, command: str | None, step: int) -> None:
    """Append a chunk that starts at ``step`` with ``command``."""
    chunks = read_chunks(run_dir)
    chunks.append({"command": command, "start_step": int(step), "started": _now(), "machine": machine()})
    _write(run_dir, chunks)


def end_chunk(run_dir: str | os.PathLike, step: int, reason: str) -> None:
    """Close the last chunk at ``step`` (``reason``: ``"max_steps"``, ``"max_minutes"``, ``"signal"``)."""
    chunks = read_chunks(run_dir)
    if chunks:
        chunks[-1].update(end_step=int(step), ended=_now(), reason=reason)
        _write(run_dir, chunks)


def _write(run_dir: str | os.PathLike, chunks: list[dict[str, Any]]) -> None:
    _write_json(Path(run_dir) / CHUNKS, chunks)


def _write_json(path: Path, data: Any) -> None:
    """``data`` as JSON at ``path``, through a temporary file moved into place."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
