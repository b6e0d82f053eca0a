"""Output folders that no two runs share, and that a run does not overwrite by accident.

Two runs started in the same second would share Hydra's default folder
``outputs/<date>/<HH-MM-SS>``. :class:`RunFolders`, a Hydra callback (``conf/config.yaml``), claims
the folder before the job starts when it comes from the config (not from a ``hydra.run.dir=``
override): with an atomic ``mkdir``, and when that folder exists already, ``<folder>-2``,
``<folder>-3``, ..., so the folder a run prints is the one only it writes.

A folder named on the command line that holds another run's results (anything but Hydra's
``.hydra/`` record and its log) is refused unless ``overwrite=true``; the earlier run's ``.hydra/``
is kept as it was. Two apps may run into their own folder again: ``evaluate`` continues (it skips
the scenes already in ``scenes.csv``) and ``train`` resumes into ``train.resume``'s folder.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from mestereo.errors import UserError

#: What Hydra itself writes into a run folder before the job starts.
HYDRA_FILES = (".hydra",)

#: Apps that may run into a folder that holds results: evaluate continues, train resumes.
CONTINUING = ("evaluate",)

# absolute output folder -> why the run may not write into it (set before the job, read by the job)
_refused: dict[str, str] = {}


def results_in(folder: str | Path) -> list[str]:
    """The names in ``folder`` that an earlier run wrote (not Hydra's record or its log), sorted.

    Example:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> (folder / ".hydra").mkdir(); (folder / "infer.log").write_text("")
        0
        >>> results_in(folder)
        []
        >>> (folder / "fused_disparity.pfm").write_text("x")
        1
        >>> results_in(folder)
        ['fused_disparity.pfm']
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.name not in HYDRA_FILES and p.suffix != ".log")


def claim_unique(folder: str | Path) -> Path:
    """Create and return ``folder``, or ``folder-2``, ``folder-3``, ... when it exists: the first name
    this process created itself (``mkdir`` is atomic, so two processes never get the same one)."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    candidate, count = folder, 1
    while True:
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            count += 1
            candidate = folder.with_name(f"{folder.name}-{count}")


def refusal(folder: str | Path, cfg: DictConfig, app: str | None) -> str | None:
    """Why a run of ``app`` with ``cfg`` may not write into ``folder``, or ``None`` when it may."""
    found = results_in(folder)
    if not found or cfg.get("overwrite", False) or app in CONTINUING:
        return None
    resume = OmegaConf.select(cfg, "train.resume", default=None)
    if resume and Path(str(resume)).expanduser().resolve() == Path(folder).resolve():
        return None
    shown = ", ".join(found[:3]) + (", ..." if len(found) > 3 else "")
    return (f"{folder} holds another run's results ({shown}): give overwrite=true to replace them, "
            "or another hydra.run.dir")


def _overridden(config: DictConfig, key: str) -> bool:
    return any(o.split("=", 1)[0].lstrip("+~") == key for o in config.hydra.overrides.hydra)


class RunFolders(Callback):
    """Hydra callback: a unique folder for every run, and no silent overwrite (see the module notes)."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        with read_write(config.hydra), open_dict(config.hydra):
            folder = Path(str(OmegaConf.select(config, "hydra.run.dir")))
            if not _overridden(config, "hydra.run.dir"):
                config.hydra.run.dir = str(claim_unique(folder))
                folder = Path(config.hydra.run.dir)
            why = refusal(folder, config, kwargs.get("config_name"))
            if why is not None:
                # keep the earlier run's record of its config: this run writes nothing
                config.hydra.output_subdir = None
                _refused[os.path.abspath(folder)] = why
            else:
                _refused.pop(os.path.abspath(folder), None)


def check_writable(folder: str | Path) -> None:
    """Raise the callback's refusal for ``folder`` (an absolute output folder), if it gave one."""
    why = _refused.get(os.path.abspath(folder))
    if why is not None:
        raise UserError(why)
