"""``train.init``: a new training run whose backend starts from trained weights, and the record of them.

The weights are a shipped name (``du2cnn_sharp``), a ``.safetensors`` / ``.pt`` file, or a run folder (its
newest checkpoint). They load strictly into the configured backend; the record (what was named, the SHA-256 of
the file read, and the steps, chunks and own ``init`` recorded with those weights) goes into the run folder, so
that every export of the run carries the lineage of what it was fine-tuned from.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from torch import nn

from mestereo.models.checkpoint import latest, load_state_dict_strict, read_state_dict, sha256
from mestereo.models.pretrained import config_path_for, read_run, shipped
from mestereo.training import history


def start_from(weights: str, backend: nn.Module) -> tuple[dict[str, Any], str]:
    """Load ``weights`` into ``backend`` (strictly); returns the lineage record and where the tensors came from.

    Raises:
        FileNotFoundError: no such file or run folder, or a folder without a checkpoint.
        ValueError: a file that cannot be read, or weights of another architecture (listing the keys).

    Example:
        >>> from mestereo.models.pretrained import pretrained_du2cnn
        >>> record, source = start_from("du2cnn_sharp", pretrained_du2cnn("du2cnn_sharp"))
        >>> record["weights"], len(record["sha256"]), record["trained_steps"] > 0
        ('du2cnn_sharp', 64, True)
    """
    path = shipped(str(Path(weights).expanduser()))
    record: dict[str, Any] = {"weights": str(weights)}
    if path.is_dir():
        checkpoint, _, step = latest(path)
        try:
            _, state, source = read_run(path)
        except KeyError as missing:
            raise ValueError(f"{checkpoint} records no Du2CNN model ({missing} is missing)") from None
        record.update(sha256=sha256(checkpoint), trained_steps=step, chunks=history.read_chunks(path),
                      init=history.read_init(path))
    else:
        state, source = read_state_dict(path), str(path)
        record["sha256"] = sha256(path)
        info = config_path_for(path)
        if info.is_file():
            earlier = json.loads(info.read_text())
            record.update(trained_steps=earlier.get("trained_steps"), chunks=earlier.get("chunks", []),
                          init=earlier.get("init"))
    load_state_dict_strict(backend, state, source=source)
    return record, source
