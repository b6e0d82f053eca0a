"""Settings of the apps that must be of one kind, checked before a run starts.

A command-line value is a string unless Hydra's grammar reads it as something else, and a config node takes
whatever it is given: ``seed=abc`` ended in a traceback deep in a run, and ``evaluate.pictures=maybe`` or
``overwrite=maybe`` counted as true (the latter removes an earlier run's results). :func:`check_options`
refuses such a value in one line naming the key.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from mestereo.errors import UserError

#: dotted key -> the kind of value it takes (a key that a run's config does not have is skipped).
KINDS = {
    "seed": "integer",
    "overwrite": "boolean",
    "evaluate.pictures": "boolean",
    "evaluate.limit": "count or null",
    "demo.scene": "integer",
    "infer.ply_hdr_colors": "boolean",
    "infer.tile": "boolean",
    "infer.tile_overlap": "integer >= 0",
    "infer.max_megapixels": "positive number or null",
    "infer.min_disparity": "number >= 0",
    "train.max_steps": "count",
    "train.warmup_steps": "integer >= 0",
    "train.min_lr": "fraction",
    "train.grad_clip": "positive number or null",  # a negative max norm would flip the gradient's sign
    "train.precision": "32 or 64",
    "train.amp": "boolean",
    "train.threads": "count or null",
    "train.num_workers": "integer >= 0",
    "train.max_minutes": "positive number or null",
    "train.evaluate": "boolean",
}

_WORDS = {
    "integer": "an integer",
    "boolean": "true or false",
    "count": "an integer >= 1",
    "count or null": "an integer >= 1, or null",
    "integer >= 0": "an integer >= 0",
    "positive number or null": "a number > 0, or null",
    "number >= 0": "a finite number >= 0",
    "fraction": "a number from 0 to 1",
    "32 or 64": "32 or 64",
}

_ABSENT = object()


def is_integer(value: object) -> bool:
    """Whether ``value`` is an integer (``true`` is not).

    Example:
        >>> is_integer(3), is_integer(True), is_integer(3.0)
        (True, False, False)
    """
    return isinstance(value, int) and not isinstance(value, bool)


def fits(value: object, kind: str) -> bool:
    """Whether ``value`` is of ``kind`` (one of the kinds of :data:`KINDS`).

    Example:
        >>> fits(3, "integer"), fits(True, "integer"), fits("maybe", "boolean"), fits(None, "count or null")
        (True, False, False, True)
    """
    integer = is_integer(value)
    number = (integer or isinstance(value, float)) and value == value  # not NaN
    if kind == "integer":
        return integer
    if kind == "boolean":
        return isinstance(value, bool)
    if kind == "count":
        return integer and value >= 1
    if kind == "count or null":
        return value is None or (integer and value >= 1)
    if kind == "integer >= 0":
        return integer and value >= 0
    if kind == "positive number or null":
        return value is None or (number and value > 0)
    if kind == "number >= 0":
        return number and 0 <= value < float("inf")
    if kind == "fraction":
        return number and 0 <= value <= 1
    if kind == "32 or 64":
        return integer and value in (32, 64)
    raise ValueError(f"unknown kind {kind!r}")


def check_options(cfg: DictConfig) -> None:
    """A :class:`~mestereo.errors.UserError` for the first key of :data:`KINDS` whose value is not of its kind."""
    for key, kind in KINDS.items():
        value = OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False)
        if value is not _ABSENT and not fits(value, kind):
            raise UserError(f"{key}={value!r}: give {_WORDS[kind]}")
