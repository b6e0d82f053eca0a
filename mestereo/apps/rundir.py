"""Output folders that no two runs share, and that a run does not overwrite by accident.

Two runs started in the same second would share Hydra's default folder
``outputs/<date>/<HH-MM-SS>``. :class:`RunFolders`, a Hydra callback (``conf/config.yaml``), claims
the folder before the job starts when it comes from the config (not from a ``hydra.run.dir=``
override): with an atomic ``mkdir``, and when that folder exists already, ``<folder>-2``,
``<folder>-3``, ..., so the folder a run prints is the one only it writes.

A folder named on the command line that holds another run's results (anything but Hydra's
``.hydra/`` record and its log) is refused unless ``overwrite=true``; the earlier run's ``.hydra/``
is kept as it was. With ``overwrite=true`` the earlier run's results are removed first (in a run
folder, one with a ``.hydra/`` record), so that none of them is left beside the new ones as if this run
had written it. Two apps may run into their own folder again: ``train`` resumes into
``train.resume``'s folder, and ``evaluate`` continues (it skips the scenes already in ``scenes.csv``),
but only with the settings that wrote those rows (:data:`FREE_TO_CHANGE` aside): another backend,
fusion or data set would be reported under the earlier rows. A multirun checks each job's folder of
the sweep the same way.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from mestereo.errors import UserError

#: What Hydra itself writes into a run folder before the job starts.
HYDRA_FILES = (".hydra",)

#: Apps that may run into a folder that holds results: evaluate continues, train resumes.
CONTINUING = ("evaluate",)

#: Settings a continued evaluate may change (they change no row it has written), as dotted prefixes.
FREE_TO_CHANGE = ("overwrite", "evaluate.limit", "evaluate.pictures")

# absolute output folder -> why the run may not write into it (set before the job, read by the job)
_refused: dict[str, str] = {}
# absolute job folder of a multirun -> its earlier run's Hydra record (file name -> text), read before the sweep
_records: dict[str, dict[str, str]] = {}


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


def refusal(folder: str | Path, cfg: DictConfig, app: str | None, record: dict[str, str] | None = None,
            key: str = "hydra.run.dir") -> str | None:
    """Why a run of ``app`` with ``cfg`` may not write into ``folder``, or ``None`` when it may. ``record``: the
    Hydra record the folder held before this run (read from it when not given); ``key``: what names the folder."""
    found = results_in(folder)
    if not found or _overwrite(cfg) or _resuming(folder, cfg):
        return None
    if app in CONTINUING:
        record = read_record(folder) if record is None else record
        changed = changed_settings(record.get("config.yaml"), cfg)
        if not changed:
            return None
        shown = ", ".join(changed[:3]) + (", ..." if len(changed) > 3 else "")
        return (f"{folder} holds the results of an {app} with other settings ({shown}): run it with the same "
                f"settings to continue, give overwrite=true to start afresh, or another {key}")
    shown = ", ".join(found[:3]) + (", ..." if len(found) > 3 else "")
    return f"{folder} holds another run's results ({shown}): give overwrite=true to replace them, or another {key}"


def _overwrite(cfg: DictConfig) -> bool:
    """``overwrite=true`` exactly: any other value (``overwrite=maybe``) removes nothing, and the app refuses it."""
    return cfg.get("overwrite", False) is True


def _resuming(folder: str | Path, cfg: DictConfig) -> bool:
    resume = OmegaConf.select(cfg, "train.resume", default=None)
    return bool(resume) and Path(str(resume)).expanduser().resolve() == Path(folder).resolve()


def read_record(folder: str | Path) -> dict[str, str]:
    """The texts of the Hydra record (``.hydra/*.yaml``) an earlier run left in ``folder``, by file name."""
    record = Path(folder) / ".hydra"
    if not record.is_dir():
        return {}
    return {p.name: p.read_text() for p in sorted(record.glob("*.yaml")) if p.is_file()}


def changed_settings(recorded: str | None, cfg: DictConfig) -> list[str]:
    """The dotted keys whose values differ between an earlier run's ``config.yaml`` text and ``cfg`` (Hydra's own
    node and :data:`FREE_TO_CHANGE` aside), each as ``key (was -> now)``; a missing or unreadable record is one
    difference of its own.

    Example:
        >>> now = OmegaConf.create({"seed": 0, "backend": {"name": "x"}, "overwrite": True})
        >>> changed_settings("seed: 0\\nbackend: {name: sgbm}\\noverwrite: false\\n", now)
        ['backend.name (sgbm -> x)']
    """
    if recorded is None:
        return ["no record of the earlier run's settings in .hydra/config.yaml"]
    try:
        old = OmegaConf.to_container(OmegaConf.create(recorded), resolve=False)
    except Exception:  # a damaged record: the settings are unknown
        return ["an unreadable .hydra/config.yaml"]
    new = OmegaConf.to_container(cfg, resolve=False)
    if not isinstance(old, dict) or not isinstance(new, dict):
        return ["an unreadable .hydra/config.yaml"]
    old.pop("hydra", None)
    new.pop("hydra", None)
    flat_old, flat_new = _flatten(old), _flatten(new)
    changed = []
    for key in sorted(set(flat_old) | set(flat_new)):
        if any(key == free or key.startswith(free + ".") for free in FREE_TO_CHANGE):
            continue
        if flat_old.get(key, "<unset>") != flat_new.get(key, "<unset>"):
            changed.append(f"{key} ({flat_old.get(key, '<unset>')} -> {flat_new.get(key, '<unset>')})")
    return changed


def _flatten(node: object, prefix: str = "") -> dict[str, object]:
    if isinstance(node, dict) and node:
        out: dict[str, object] = {}
        for key, value in node.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: node}


def clear_results(folder: str | Path, cfg: DictConfig) -> list[str]:
    """With ``overwrite=true``: remove what an earlier run wrote into the run folder ``folder`` (one with a
    ``.hydra/`` record; its record and logs stay, a folder resumed by ``train.resume`` is left whole); returns the
    names removed."""
    folder = Path(folder)
    if not _overwrite(cfg) or not (folder / ".hydra").is_dir() or _resuming(folder, cfg):
        return []
    removed = results_in(folder)
    for name in removed:
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    return removed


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
                clear_results(folder, config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        # every job writes its record before it starts: keep the earlier sweep's, to compare and to restore
        _records.clear()
        sweep = Path(str(OmegaConf.select(config, "hydra.sweep.dir")))
        if sweep.is_dir():
            for job in sorted(p for p in sweep.iterdir() if p.is_dir()):
                if results_in(job):
                    _records[os.path.abspath(job)] = read_record(job)

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        if OmegaConf.select(config, "hydra.mode") != RunMode.MULTIRUN:
            return  # a single run was checked before Hydra wrote its record
        folder = os.path.abspath(str(config.hydra.runtime.output_dir))
        record = _records.get(folder)
        if record is None:
            _refused.pop(folder, None)
            return
        why = refusal(folder, config, str(config.hydra.job.config_name), record, "hydra.sweep.dir")
        if why is None:
            _refused.pop(folder, None)
            clear_results(folder, config)
            return
        _refused[folder] = why
        for name, text in record.items():  # this job writes nothing: the earlier record as it was
            (Path(folder) / ".hydra" / name).write_text(text)


def check_writable(folder: str | Path) -> None:
    """Raise the callback's refusal for ``folder`` (an absolute output folder), if it gave one."""
    why = _refused.get(os.path.abspath(folder))
    if why is not None:
        raise UserError(why)
