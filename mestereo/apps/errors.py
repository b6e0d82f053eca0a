"""User errors (:class:`mestereo.errors.UserError`, a bad value, a missing file), reported as one line.

The apps and the layers below raise :class:`~mestereo.errors.UserError` for bad input. Each app's Hydra main runs inside
:func:`reporting_user_errors`, which prints such an error (and a configuration error: a bad value
given to a config node, a mandatory value not set) as one line on stderr, without a traceback, and
exits with status 2. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from hydra.errors import CompactHydraException, InstantiationException, OverrideParseException
from omegaconf import DictConfig
from omegaconf.errors import MissingMandatoryValue

from mestereo.apps.options import check_options
from mestereo.errors import UserError, describe, one_line

USER_ERROR_STATUS = 2  # exit status of a user error (as argparse uses for a usage error)


def config_error_message(error: BaseException) -> str:
    """One line from one of Hydra's configuration errors: its message without the search path it
    lists, and the first line of its OmegaConf cause when that adds something."""
    message = str(error).split("Config search path:")[0]
    cause = str(error.__cause__).strip().splitlines()[0] if error.__cause__ is not None else ""
    if cause and cause not in message:
        message = f"{message.rstrip()} ({cause})"
    return one_line(message)


def instantiation_message(error: BaseException) -> str | None:
    """One line for a constructor's ``ValueError``/``TypeError`` that Hydra's ``instantiate`` wrapped: the
    argument named in the config's terms (``fusion.sigma must be ...``, not ``pipeline.fusion``)."""
    cause = error.__cause__
    if not isinstance(cause, ValueError | TypeError):
        return None
    found = re.search(r"full_key: (\S+)", str(error))
    # the pipeline's stages are the config's groups: pipeline.fusion is what fusion=... and fusion.x=... set
    node = found.group(1).removeprefix("pipeline.") if found else ""
    text = one_line(str(cause))
    word = re.match(r"([\w.]+) ", text)
    if node and word:
        return f"{node}.{text}"
    return f"{node}: {text}" if node else text


#: What a command-line value that Hydra's lexer refuses needs.
QUOTE_HINT = ("quote a value with spaces or non-ASCII characters, the quotes inside the shell's: "
              "'data.root=\"my folder\"'")


def environment_message(error: BaseException) -> str | None:
    """One line for a fault of the machine rather than of the code: a file or folder that cannot be
    written, memory that runs out."""
    if isinstance(error, MemoryError | torch.OutOfMemoryError) or (
            isinstance(error, RuntimeError) and "not enough memory" in str(error)):
        return ("out of memory: give smaller images, or run them in tiles (infer.tile=true, "
                "infer.max_megapixels=...)")
    if isinstance(error, OSError) and error.filename is not None:
        return describe(error)
    return None


def optional_dependency(error: BaseException) -> str | None:
    """The line of an ImportError that names its extra (``pip install ...``), found anywhere in the chain of
    causes (Hydra wraps errors raised while it builds an object): an optional dependency that is missing."""
    seen = set()
    while error is not None and id(error) not in seen:
        seen.add(id(error))
        if isinstance(error, ImportError) and "pip install" in str(error):
            return one_line(str(error))
        error = error.__cause__ or error.__context__
    return None


def error_message(error: BaseException) -> str | None:
    """The one-line message for a user, configuration or environment error, ``None`` for anything else
    (a bug)."""
    if isinstance(error, UserError):
        return one_line(str(error))
    if (missing := optional_dependency(error)) is not None:
        return missing
    if isinstance(error, MissingMandatoryValue):
        return f"{error.full_key} is not set: give it on the command line ({error.full_key}=...)"
    if isinstance(error, InstantiationException) and (message := instantiation_message(error)):
        return message
    if isinstance(error, OverrideParseException):
        return f"{config_error_message(error)} ({QUOTE_HINT})"
    if isinstance(error, CompactHydraException):
        return config_error_message(error)
    return environment_message(error)


def report(prog: str, message: str) -> int:
    """Print ``<prog>: error: <message>`` on stderr; returns the exit status of a user error."""
    sys.stderr.write(f"{prog}: error: {one_line(message)}\n")
    return USER_ERROR_STATUS


@contextmanager
def reporting_user_errors(cfg: DictConfig | None = None) -> Iterator[None]:
    """Run an app's body: a user or configuration error becomes one line on stderr and exit status 2.

    It exits (``SystemExit``) instead of letting the error reach Hydra, which would print it with
    a traceback. The program name is ``sys.argv[0]`` (``mestereo <app>`` when run by the command line).
    With the app's ``cfg`` its typed settings are checked first (:func:`~mestereo.apps.options.check_options`).
    """
    try:
        if cfg is not None:
            check_options(cfg)
        yield
    except Exception as error:
        message = error_message(error)
        if message is None:
            raise
        raise SystemExit(report(sys.argv[0], message)) from error
